// Constants shared by the BRDF (brdf.glsl) and its LTC fit (ltc.glsl).
const float PI = 3.14159265358979;
const float STORM_EPSILON = 0.001;  // Storm's epsilon in its GGX D and specular denominator
