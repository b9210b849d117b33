// clfx-effect: swirl
// A twist around a centre: pixels within `radius` (a share of the frame height) are rotated by up to
// `strength` radians, most at the centre. An example of a custom clfx effect (see the README).
// param: strength float 1.5 [-12, 12]
// param: centre float2 0.5,0.5 [0, 1]
// param: radius float 0.35 [0.001, 2]

float4 swirl(const clfx_fx* fx, float4 color, float strength, float2 centre, float radius)
{
    float2 size = (float2)((float)fx->width, (float)fx->height);
    float2 c = centre * size;
    float2 p = (float2)((float)fx->x + 0.5f, (float)fx->y + 0.5f) - c;
    float r = length(p) / (radius * size.y);
    if (r >= 1.0f) return color;
    float a = strength * (1.0f - r) * (1.0f - r);
    float ca = cos(a), sa = sin(a);
    return clfx_fx_sample(fx, c + (float2)(ca * p.x - sa * p.y, sa * p.x + ca * p.y));
}
