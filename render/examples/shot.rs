//! Renders one frame of a preset rig to PNG + truth JSON (a development aid).
//! `cargo run -p render --example shot --release -- OUT_DIR [preset] [range_m] [contrast]`
use nalgebra::Vector3;
use render::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = std::path::PathBuf::from(args.get(1).map(String::as_str).unwrap_or("/tmp/shot"));
    let preset: Preset = serde_json::from_str(&format!("\"{}\"", args.get(2).map(String::as_str).unwrap_or("cam752")))?;
    let range: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(300.0);
    let contrast: CloudContrast =
        serde_json::from_str(&format!("\"{}\"", args.get(4).map(String::as_str).unwrap_or("medium")))?;
    std::fs::create_dir_all(&out)?;
    let scene = SceneConfig { clouds: CloudConfig { contrast, ..Default::default() }, ..Default::default() };
    let mut r = Renderer::new(&scene, 1, Mesh::cessna172(11.0, 8.25), 1000.0)?;
    println!("adapter: {}", r.adapter_name());
    let cams = preset.cameras(ColorMode::Rgb);
    let own = BodyPose::from_euler(Vector3::zeros(), [0.0, 2f64.to_radians(), 0.0]);
    let intr = IntruderPose {
        name: "C172".into(),
        position_ned_m: Vector3::new(range, 0.1 * range, -0.03 * range),
        euler_rad: [0.3, 0.0, 200f64.to_radians()],
        wingspan_m: 11.0,
    };
    let t = std::time::Instant::now();
    let frames = r.render(&cams, &own, &[intr], 0.0)?;
    println!("rendered {} frames in {:?}", frames.len(), t.elapsed());
    for f in &frames {
        let p = out.join(format!("{}.png", f.truth.camera));
        f.save_png(&p)?;
        std::fs::write(out.join(format!("{}.json", f.truth.camera)), serde_json::to_string_pretty(&f.truth)?)?;
    }
    Ok(())
}
