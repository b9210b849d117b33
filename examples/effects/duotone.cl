// clfx-effect: duotone
// Maps luma onto a two-colour ramp (shadows -> highlights) and mixes it in by `amount`; `steps` > 1
// quantises the ramp. An example of a custom clfx effect (see the README).
// param: shadows float4 0.05,0.1,0.35,1 [0, 1]
// param: highlights float4 1.0,0.8,0.45,1 [0, 1]
// param: amount float 1.0 [0, 1]
// param: steps int 0 [0, 64]

float4 duotone(const clfx_fx* fx, float4 color, float4 shadows, float4 highlights, float amount, int steps)
{
    float l = clamp(clfx_luma(color.xyz), 0.0f, 1.0f);
    if (steps > 1) l = floor(l * (float)steps) / (float)(steps - 1);
    float3 tone = mix(shadows.xyz, highlights.xyz, clamp(l, 0.0f, 1.0f));
    return (float4)(mix(color.xyz, tone, amount), color.w);
}
