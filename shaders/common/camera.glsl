// The camera's matrices (column-vector convention; view space is USD's camera space).
uniform mat4 u_view;
uniform mat4 u_projection;
