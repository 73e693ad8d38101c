// An intruder drawn into its own supersampled tile: a grid of s×s samples
// per sensor pixel, rotated against the pixels, over the tile's window of the
// image; read back and resolved on the CPU (gpu.rs `composite`).

struct Intr {
    // cam_from_model rows, translation (m, camera frame) in w.
    m0: vec4f, m1: vec4f, m2: vec4f,
    // fx, fy, cx, cy (image pixels, OpenCV centres).
    proj: vec4f,
    // Homogeneous image point (U, V, z) → tile texel A (xyz), and the tile's width (w) …
    map_a: vec4f,
    // … → texel B, and the tile's height: the rotated sample grid.
    map_b: vec4f,
    // Near and far plane, m.
    depth: vec4f,
    // Sun direction in the camera frame; ambient light.
    sun_cam: vec4f,
    // Up direction in the camera frame; direct light.
    up_cam: vec4f,
    // Sun colour.
    color: vec4f,
}

@group(0) @binding(0) var<uniform> u: Intr;

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) normal_cam: vec3f,
    @location(1) albedo: f32,
}

@vertex
fn vs(@location(0) pos: vec3f, @location(1) normal: vec3f, @location(2) albedo: f32) -> VsOut {
    let p = vec3f(dot(u.m0.xyz, pos) + u.m0.w, dot(u.m1.xyz, pos) + u.m1.w, dot(u.m2.xyz, pos) + u.m2.w);
    let uv = vec3f(u.proj.x * p.x + u.proj.z * p.z, u.proj.y * p.y + u.proj.w * p.z, p.z);
    let a = dot(u.map_a.xyz, uv);
    let b = dot(u.map_b.xyz, uv);
    let near = u.depth.x;
    let far = u.depth.y;
    var out: VsOut;
    out.clip = vec4f(2.0 * a / u.map_a.w - p.z, p.z - 2.0 * b / u.map_b.w, far * (p.z - near) / (far - near), p.z);
    out.normal_cam = vec3f(dot(u.m0.xyz, normal), dot(u.m1.xyz, normal), dot(u.m2.xyz, normal));
    out.albedo = albedo;
    return out;
}

@fragment
fn fs(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4f {
    var n = normalize(in.normal_cam);
    if !front {
        n = -n;
    }
    let sky = 0.7 + 0.3 * dot(n, u.up_cam.xyz);
    let l = in.albedo * (u.sun_cam.w * sky + u.up_cam.w * max(dot(n, u.sun_cam.xyz), 0.0));
    return vec4f(l * u.color.rgb, 1.0);
}
