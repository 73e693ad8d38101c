// Sky, haze, cloud layer and terrain: one ray per pixel, analytic geometry,
// precomputed textures sampled at an explicit LOD (no derivatives, no
// anisotropic filtering). Two fans of triangles split the image exactly at
// the horizon (the ring of directions at the horizon's dip), so each pixel
// runs only the sky or only the ground shader: a software rasteriser runs
// both sides of a per-pixel branch, but never shades a pixel it does not cover.

struct Bg {
    // ned_from_cam, columns.
    c0: vec4f, c1: vec4f, c2: vec4f,
    // fx, fy, cx, cy (pixels, OpenCV centres).
    intr: vec4f,
    // Sun direction (NED), cos of the sun disc radius.
    sun: vec4f,
    // Camera east / period, north / period (fractional), height above ground m, earth radius m.
    pos: vec4f,
    // The same on the 16× macro-variation scale; terrain texel m; LOD bias.
    macro_pos: vec4f,
    // Cloud plane height above the camera (signed, m); threshold (1 - coverage); peak opacity; period m.
    cloud: vec4f,
    // Camera east / cloud period, north / cloud period; lit and shadowed luminance.
    cloud_pos: vec4f,
    // Zenith colour; haze extinction 1/m.
    zenith: vec4f,
    // Horizon (haze) colour; 1 for grayscale output.
    horizon: vec4f,
    // Sun colour; light on flat ground.
    sun_color: vec4f,
    // fx for the LOD; cloud fade extinction 1/m; ground texture period m; horizon dip rad.
    misc: vec4f,
    // Image width and height, pixels.
    size: vec4f,
}

// Grayscale pipelines bind a one-channel (luminance) terrain: a quarter of
// the filtering work on a software rasteriser.
override GRAY: bool = false;

@group(0) @binding(0) var<uniform> u: Bg;
@group(0) @binding(1) var terrain: texture_2d<f32>;
@group(0) @binding(2) var clouds: texture_2d<f32>;
@group(0) @binding(3) var samp: sampler;


const RING: u32 = 256u;

struct VsOut {
    @builtin(position) pos: vec4f,
    @location(0) ray: vec3f,
}

// Corner `i` of a fan from the zenith (`down` = -1) or the nadir (+1) to the horizon ring.
fn fan(i: u32, down: f32) -> VsOut {
    let k = i / 3u;
    let corner = i % 3u;
    var d: vec3f;
    if corner == 0u {
        d = vec3f(0.0, 0.0, down);
    } else {
        let j = k + corner - 1u;
        let az = f32(j % RING) * (6.28318530718 / f32(RING));
        // The ground fan reaches 2 px above the horizon and is drawn last, so
        // rounding cannot open a gap between the fans; its pixels above the
        // true horizon get the far-haze colour, which is what the sky is there.
        let dip = u.misc.w - select(0.0, 2.0 / u.intr.x, down > 0.0);
        d = vec3f(cos(dip) * cos(az), cos(dip) * sin(az), sin(dip));
    }
    // Camera frame: rows of cam_from_ned are the columns c0..c2 of ned_from_cam.
    let p = vec3f(dot(u.c0.xyz, d), dot(u.c1.xyz, d), dot(u.c2.xyz, d));
    let near = 1e-4;
    var out: VsOut;
    // Pixel (u, v) = (fx x/z + cx, fy y/z + cy); NDC from pixel centres.
    let ul = u.intr.x * p.x + (u.intr.z + 0.5) * p.z;
    let vl = u.intr.y * p.y + (u.intr.w + 0.5) * p.z;
    out.pos = vec4f(2.0 * ul / u.size.x - p.z, p.z - 2.0 * vl / u.size.y, (p.z - near) * 0.5, p.z);
    out.ray = d;
    return out;
}

@vertex
fn vs_sky(@builtin(vertex_index) i: u32) -> VsOut {
    return fan(i, -1.0);
}

@vertex
fn vs_ground(@builtin(vertex_index) i: u32) -> VsOut {
    return fan(i, 1.0);
}

fn sky(d: vec3f) -> vec3f {
    let e1 = 1.0 - max(-d.z, 0.0);
    let w = e1 * e1 * e1 * e1 * e1;
    var c = mix(u.zenith.rgb, u.horizon.rgb, w);
    let cg = max(dot(d, u.sun.xyz), 0.0);
    // x^8 and x^256 by squaring: pow() is exp2(log2()), costly on a CPU rasteriser.
    let g2 = cg * cg;
    let g8 = g2 * g2 * g2 * g2;
    let g32 = g8 * g8 * g8 * g8;
    let g256 = g32 * g32 * g32 * g32 * g32 * g32 * g32 * g32;
    c += u.sun_color.rgb * (0.10 * g8 + 0.35 * g256);
    if cg > u.sun.w {
        c = vec3f(1.0);
    }
    return c;
}

// Distance to the ground sphere along d (stable nearer root); < 0 on a miss.
fn ground_t(d: vec3f) -> f32 {
    let sin_e = -d.z;
    let h = u.pos.z;
    let big_r = u.pos.w;
    let b = (big_r + h) * sin_e;
    let c = h * (2.0 * big_r + h);
    let disc = b * b - c;
    return select(-1.0, c / (-b + sqrt(max(disc, 0.0))), disc > 0.0 && sin_e < 0.0);
}

// Pixels of the ground fan between a ring chord and the true horizon (under
// 1e-5 rad) miss the sphere: they get the fully hazed far ground.
fn ground_or_far(d: vec3f) -> f32 {
    let t = ground_t(d);
    return select(1e8, t, t > 0.0);
}

fn ground(d: vec3f, t: f32) -> vec3f {
    let period = u.misc.z;
    let uv = u.pos.xy + vec2f(d.y, d.x) * (t / period);
    // Implicit derivatives: the rasteriser picks one LOD per 2×2 quad, far
    // cheaper on llvmpipe than a per-pixel explicit LOD.
    let texel = textureSample(terrain, samp, uv);
    let g = select(texel.rgb, vec3f(texel.r), GRAY);
    let lit = g * u.sun_color.rgb * u.sun_color.w;
    return mix(lit, u.horizon.rgb, 1.0 - exp(-u.zenith.w * t));
}

// The cloud layer (a horizontal plane) over `col`, when the ray meets it.
fn clouds_over(col: vec3f, d: vec3f) -> vec3f {
    let sin_e = -d.z;
    // Rays parallel to the layer or pointing away from it: no cloud (and no inf/NaN in the sample).
    let t_raw = u.cloud.x / sin_e;
    let valid = t_raw > 0.0 && t_raw < 1e6;
    let t_c = select(0.0, t_raw, valid);
    let cuv = u.cloud_pos.xy + vec2f(d.y, d.x) * (t_c / u.cloud.w);
    let n = textureSample(clouds, samp, cuv).r;
    let thr = u.cloud.y;
    // One exponential for both the haze on the cloud and its fade with distance.
    let clear = exp(-u.zenith.w * t_c);
    let a = select(0.0, u.cloud.z * smoothstep(thr, thr + 0.12, n) * clear, valid);
    let dens = smoothstep(thr, 1.0, n);
    let lum = mix(u.cloud_pos.z, u.cloud_pos.w, dens);
    let cloud_rgb = mix(u.horizon.rgb, lum * u.sun_color.rgb, clear);
    return mix(col, cloud_rgb, a);
}

fn out(col: vec3f) -> vec4f {
    let l = dot(col, vec3f(0.299, 0.587, 0.114));
    return select(vec4f(col, 1.0), vec4f(l, l, l, 1.0), GRAY);
}

@fragment
fn fs_sky(in: VsOut) -> @location(0) vec4f {
    return out(sky(normalize(in.ray)));
}

@fragment
fn fs_sky_clouds(in: VsOut) -> @location(0) vec4f {
    let d = normalize(in.ray);
    return out(clouds_over(sky(d), d));
}

@fragment
fn fs_ground(in: VsOut) -> @location(0) vec4f {
    let d = normalize(in.ray);
    return out(ground(d, ground_or_far(d)));
}

@fragment
fn fs_ground_clouds(in: VsOut) -> @location(0) vec4f {
    let d = normalize(in.ray);
    return out(clouds_over(ground(d, ground_or_far(d)), d));
}
