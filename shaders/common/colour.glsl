// Rec. 709 luminance weights (the working space's primaries): usdrender/scene/dome_directions.py
// REC709_LUMA on the host.
const vec3 REC709_LUMA = vec3(0.2126, 0.7152, 0.0722);
