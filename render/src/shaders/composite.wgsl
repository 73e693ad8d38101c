// Resolves an intruder tile to sensor pixels (box filter over s×s texels:
// the pixel's exact coverage to 1/s²), hazes it by range, dims it by the
// cloud in front of it and blends it over the background (premultiplied).

struct Comp {
    // Tile origin x0, y0 and size w, h, sensor pixels.
    tile: vec4f,
    // Supersampling factor; haze amount (0..1); cloud transmittance; 1 for grayscale.
    params: vec4f,
    // Haze colour.
    haze: vec4f,
    // Image width, height.
    frame: vec4f,
}

@group(0) @binding(0) var<uniform> u: Comp;
@group(0) @binding(1) var tile: texture_2d<f32>;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    let corner = vec2f(f32(i & 1u), f32((i >> 1u) & 1u));
    let px = u.tile.xy + corner * u.tile.zw;
    return vec4f(px.x / u.frame.x * 2.0 - 1.0, 1.0 - px.y / u.frame.y * 2.0, 0.0, 1.0);
}

@fragment
fn fs(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let s = i32(u.params.x);
    let local = vec2i(floor(frag.xy - u.tile.xy)) * s;
    var acc = vec4f(0.0);
    for (var j = 0; j < s; j++) {
        for (var i = 0; i < s; i++) {
            acc += textureLoad(tile, local + vec2i(i, j), 0);
        }
    }
    acc /= f32(s * s);
    let k = u.params.y;
    var rgb = acc.rgb * (1.0 - k) + u.haze.rgb * (k * acc.a);
    let tau = u.params.z;
    rgb *= tau;
    let a = acc.a * tau;
    if u.params.w > 1.5 {
        // Coverage mode (tests): the resolved coverage itself, over black.
        return vec4f(acc.a, acc.a, acc.a, acc.a);
    }
    if u.params.w > 0.5 {
        let l = dot(rgb, vec3f(0.299, 0.587, 0.114));
        return vec4f(l, l, l, a);
    }
    return vec4f(rgb, a);
}
