// The UsdLux / OpenEXR lat-long parameterization (usdrender/scene/envmap.py): texture row 0
// is latitude +pi/2 (+Y), u = 0 is longitude +pi; longitude 0 looks along +Z, +pi/2 along +X.
// Environment textures are uploaded top row first, so t = 0 is that first row.
const float LATLONG_PI = 3.14159265358979;

vec2 latlong_uv(vec3 d) {
    float longitude = atan(d.x, d.z);
    float latitude = asin(clamp(d.y, -1.0, 1.0));
    return vec2(0.5 * (1.0 - longitude / LATLONG_PI), 0.5 - latitude / LATLONG_PI);
}

vec3 latlong_direction(vec2 uv) {
    float longitude = LATLONG_PI * (1.0 - 2.0 * uv.x);
    float latitude = LATLONG_PI * (0.5 - uv.y);
    return vec3(sin(longitude) * cos(latitude), sin(latitude), cos(longitude) * cos(latitude));
}
