//! The wgpu renderer: background pass, per-intruder supersampled tiles,
//! readback, and the tiles' resolve on the CPU. Headless; any adapter (a
//! GPU, Mesa lavapipe, llvmpipe).

use crate::camera::{BodyPose, Camera, ColorMode};
use crate::clouds::{CLOUD_TEXEL_M, CloudLayer};
use crate::mesh::{Mesh, Vertex};
use crate::scene::{EARTH_RADIUS_M, SceneConfig};
use crate::textures::{self, CLOUD_SIZE, MipChain, TERRAIN_SIZE};
use crate::truth::{self, FrameTruth, IntruderPose};
use crate::{Frame, RenderError};
use nalgebra::Vector3;
use std::collections::HashMap;
use wgpu::util::DeviceExt;

/// Most supersampling per axis of an intruder tile.
pub const MAX_SUPERSAMPLE: u32 = 64;
/// Least supersampling per axis (close-ups, where the budget runs out).
pub const MIN_SUPERSAMPLE: u32 = 4;
/// Samples (s² per pixel of the tile window) an intruder tile may use.
const MAX_TILE_TEXELS: u32 = 1 << 16;
/// Rotation of an intruder tile's sample grid against the pixel grid, rad (atan ½).
const TILE_GRID_RAD: f64 = 0.463_647_609_000_806_1;
use crate::truth::NEAR_M;
/// Triangles per horizon fan (`RING` in background.wgsl).
const HORIZON_RING: u32 = 256;

/// Samples per pixel and axis of a `tw` × `th` px intruder tile: a texel
/// budget (small, distant targets get up to 64×64), not under 4×4 — unless
/// the rotated grid's texture (up to 1.34× the tile's side) or its readback
/// (4 bytes a texel, rows padded to 256 bytes, the buffer rounded up to a
/// power of two) would pass the device's limits: an intruder filling a
/// 2200×1100 frame at 4×4 needs ~270 MB where lavapipe allows 256 MB.
fn tile_supersample(tw: u32, th: u32, max_dimension: u32, max_buffer_bytes: u64) -> u32 {
    let s = ((f64::from(MAX_TILE_TEXELS) / f64::from(tw.max(1) * th.max(1))).sqrt().floor() as u32)
        .clamp(MIN_SUPERSAMPLE, MAX_SUPERSAMPLE);
    let (sin, cos) = TILE_GRID_RAD.sin_cos();
    let (twf, thf) = (f64::from(tw), f64::from(th));
    let fits = |s: u32| {
        let sf = f64::from(s);
        let used_w = (sf * (twf * cos + thf * sin)).ceil() as u64 + 2;
        let used_h = (sf * (twf * sin + thf * cos)).ceil() as u64 + 2;
        let (bucket_w, bucket_h) = (used_w.div_ceil(64) * 64, used_h.div_ceil(64) * 64);
        let bytes = (used_w * 4).div_ceil(256) * 256 * used_h;
        bucket_w.max(bucket_h) <= u64::from(max_dimension) && bytes.next_power_of_two() <= max_buffer_bytes
    };
    (1..=s).rev().find(|&s| fits(s)).unwrap_or(1)
}

/// A target texture with its readback buffer.
struct Target {
    view: wgpu::TextureView,
    texture: wgpu::Texture,
    buffer: wgpu::Buffer,
    padded_row: u32,
}

pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    /// Sky, sky + clouds, ground, ground + clouds; each gray and RGB.
    bg: [[wgpu::RenderPipeline; 2]; 4],
    bg_layout: wgpu::BindGroupLayout,
    intr: wgpu::RenderPipeline,
    terrain_view: wgpu::TextureView,
    terrain_gray_view: wgpu::TextureView,
    cloud_view: wgpu::TextureView,
    sampler: wgpu::Sampler,
    vertices: wgpu::Buffer,
    vertex_count: u32,
    mesh: Mesh,
    /// The mesh's bounding radius (once, not per tile).
    mesh_radius_m: f64,
    scene: SceneConfig,
    clouds: CloudLayer,
    ground_down_m: f64,
    /// Texture offset (north, east), m, from the scene seed.
    offset_m: [f64; 2],
    /// Frame targets by (width, height, colour, camera index in the call):
    /// every camera of a rig renders in the same submission.
    targets: HashMap<(u32, u32, ColorMode, usize), Target>,
    coverage_only: bool,
    /// Intruder tile textures (colour, depth) by (width, height, slot).
    tiles: HashMap<(u32, u32, usize), (wgpu::TextureView, wgpu::TextureView, wgpu::Texture)>,
    /// Readback buffers of the tiles of one submission, by order of encoding.
    tile_buffers: Vec<Option<wgpu::Buffer>>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").field("adapter", &self.info.name).finish_non_exhaustive()
    }
}

fn format_of(color: ColorMode) -> wgpu::TextureFormat {
    match color {
        ColorMode::Gray => wgpu::TextureFormat::R8Unorm,
        ColorMode::Rgb => wgpu::TextureFormat::Rgba8Unorm,
    }
}

fn upload(device: &wgpu::Device, queue: &wgpu::Queue, chain: &MipChain, label: &str) -> wgpu::TextureView {
    let format = if chain.channels == 4 { wgpu::TextureFormat::Rgba8Unorm } else { wgpu::TextureFormat::R8Unorm };
    let size = chain.size as u32;
    let tex = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: size, height: size, depth_or_array_layers: 1 },
        mip_level_count: chain.levels.len() as u32,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (level, data) in chain.levels.iter().enumerate() {
        let s = (size >> level).max(1);
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &tex,
                mip_level: level as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(s * chain.channels as u32),
                rows_per_image: Some(s),
            },
            wgpu::Extent3d { width: s, height: s, depth_or_array_layers: 1 },
        );
    }
    tex.create_view(&wgpu::TextureViewDescriptor::default())
}

fn uniform(device: &wgpu::Device, data: &[[f32; 4]]) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(data),
        usage: wgpu::BufferUsages::UNIFORM,
    })
}

fn v4(v: Vector3<f64>, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

fn rgb4(c: [f32; 3], w: f32) -> [f32; 4] {
    [c[0], c[1], c[2], w]
}

impl Renderer {
    /// Opens an adapter (a GPU when there is one, else Mesa's CPU drivers),
    /// builds the scene's textures and uploads the intruder mesh.
    /// `ground_down_m`: the ground's NED down coordinate.
    pub fn new(scene: &SceneConfig, seed: u64, mesh: Mesh, ground_down_m: f64) -> Result<Self, RenderError> {
        scene.validate().map_err(RenderError::Config)?;
        // Vulkan first (a GPU, or lavapipe); GL (llvmpipe) only when there is no
        // Vulkan driver — probing EGL alone prints display-server complaints.
        let open = |backends| {
            let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
                backends,
                ..wgpu::InstanceDescriptor::new_without_display_handle()
            });
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            }))
        };
        let adapter = open(wgpu::Backends::VULKAN).or_else(|_| open(wgpu::Backends::GL)).map_err(|e| {
            RenderError::NoAdapter(format!(
                "{e} (on a machine without a GPU install Mesa's CPU Vulkan driver: apt-get install mesa-vulkan-drivers libvulkan1)"
            ))
        })?;
        let info = adapter.get_info();
        tracing::info!(adapter = %info.name, backend = ?info.backend, "render adapter");
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("saa-render"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        device.on_uncaptured_error(std::sync::Arc::new(|e| tracing::error!("wgpu: {e}")));

        let module = |src: &str, label: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
        };
        let bg_mod = module(include_str!("shaders/background.wgsl"), "background");
        let intr_mod = module(include_str!("shaders/intruder.wgsl"), "intruder");

        let gray = format_of(ColorMode::Gray);
        let rgb = format_of(ColorMode::Rgb);
        let tri = wgpu::PrimitiveTopology::TriangleList;
        // One explicit layout: the background variants use different subsets of it.
        let tex_entry = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let bg_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("background"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                tex_entry(1),
                tex_entry(2),
                wgpu::BindGroupLayoutEntry {
                    binding: 3,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let bg_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("background"),
            bind_group_layouts: &[Some(&bg_layout)],
            immediate_size: 0,
        });
        let bg_variant = |vs: &str, fs: &str, format| {
            let gray_constant = [("GRAY", if format == gray { 1.0 } else { 0.0 })];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(fs),
                layout: Some(&bg_pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &bg_mod,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState { topology: tri, ..Default::default() },
                depth_stencil: None,
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &bg_mod,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &gray_constant,
                        ..Default::default()
                    },
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let bg = [
            ("vs_sky", "fs_sky"),
            ("vs_sky", "fs_sky_clouds"),
            ("vs_ground", "fs_ground"),
            ("vs_ground", "fs_ground_clouds"),
        ]
        .map(|(vs, fs)| [bg_variant(vs, fs, gray), bg_variant(vs, fs, rgb)]);
        let intr = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("intruder"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &intr_mod,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32],
                })],
            },
            primitive: wgpu::PrimitiveState { topology: tri, cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: wgpu::TextureFormat::Depth32Float,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &intr_mod,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: rgb,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });

        let clouds = CloudLayer::new(scene, seed);
        let offset_m = clouds.offset_m();
        let seed = scene.seed.unwrap_or(seed);
        let terrain = textures::terrain(seed);
        let terrain_view = upload(&device, &queue, &terrain, "terrain");
        let terrain_gray_view = upload(&device, &queue, &terrain.luminance(), "terrain luminance");
        let cloud_view = upload(&device, &queue, &clouds.noise, "clouds");
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Nearest,
            anisotropy_clamp: 1,
            ..Default::default()
        });
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("intruder mesh"),
            contents: bytemuck::cast_slice(&mesh.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        Ok(Self {
            device,
            queue,
            info,
            bg,
            bg_layout,
            intr,
            terrain_view,
            terrain_gray_view,
            cloud_view,
            sampler,
            vertex_count: mesh.vertices.len() as u32,
            vertices,
            mesh_radius_m: mesh.radius_m(),
            mesh,
            scene: scene.clone(),
            clouds,
            ground_down_m,
            offset_m,
            targets: HashMap::new(),
            coverage_only: false,
            tiles: HashMap::new(),
            tile_buffers: Vec::new(),
        })
    }

    /// The adapter's name and backend, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan)".
    pub fn adapter_name(&self) -> String {
        format!("{} ({:?})", self.info.name, self.info.backend)
    }

    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    fn target(&mut self, w: u32, h: u32, color: ColorMode, index: usize) -> &Target {
        let device = &self.device;
        self.targets.entry((w, h, color, index)).or_insert_with(|| {
            let texture = device.create_texture(&wgpu::TextureDescriptor {
                label: Some("frame"),
                size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: format_of(color),
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let bpp = if color == ColorMode::Gray { 1 } else { 4 };
            let padded_row = (w * bpp).div_ceil(256) * 256;
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: u64::from(padded_row) * u64::from(h),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            Target { view: texture.create_view(&Default::default()), texture, buffer, padded_row }
        })
    }

    /// Renders only the intruders' resolved pixel coverage (0..1 as 0..255)
    /// over black, through the same tiles and resolve as `render`: the
    /// silhouette the geometry tests measure.
    pub fn render_coverage(
        &mut self,
        cameras: &[Camera],
        own: &BodyPose,
        intruders: &[IntruderPose],
    ) -> Result<Vec<Frame>, RenderError> {
        self.coverage_only = true;
        let frames = self.render(cameras, own, intruders, 0.0);
        self.coverage_only = false;
        frames
    }

    /// Renders every camera for one own pose; one submission, one wait.
    pub fn render(
        &mut self,
        cameras: &[Camera],
        own: &BodyPose,
        intruders: &[IntruderPose],
        t_s: f64,
    ) -> Result<Vec<Frame>, RenderError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut encoder = self.device.create_command_encoder(&Default::default());
        let mut truths = Vec::with_capacity(cameras.len());
        let mut tiles: Vec<Vec<TileDraw>> = Vec::with_capacity(cameras.len());
        let mut next_buffer = 0;
        for (index, cam) in cameras.iter().enumerate() {
            if cam.width == 0 || cam.height == 0 {
                return Err(RenderError::Config(format!("camera {}: empty image", cam.name)));
            }
            let (truth, cam_tiles) =
                self.encode_camera(&mut encoder, cam, index, own, intruders, t_s, &mut next_buffer);
            truths.push(truth);
            tiles.push(cam_tiles);
        }
        let mut keys = Vec::with_capacity(cameras.len());
        for (index, cam) in cameras.iter().enumerate() {
            let key = (cam.width, cam.height, cam.color, index);
            let t = self.target(cam.width, cam.height, cam.color, index);
            encoder.copy_texture_to_buffer(
                t.texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &t.buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(t.padded_row),
                        rows_per_image: None,
                    },
                },
                wgpu::Extent3d { width: cam.width, height: cam.height, depth_or_array_layers: 1 },
            );
            keys.push(key);
        }
        self.queue.submit([encoder.finish()]);
        for k in &keys {
            self.targets[k].buffer.slice(..).map_async(wgpu::MapMode::Read, |_| {});
        }
        for tile in tiles.iter().flatten() {
            self.tiles_buffer(tile.buffer).slice(..tile.bytes).map_async(wgpu::MapMode::Read, |_| {});
        }
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| RenderError::Readback(e.to_string()))?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Device(e.to_string()));
        }
        let mut frames = Vec::with_capacity(cameras.len());
        for (((cam, truth), k), cam_tiles) in cameras.iter().zip(truths).zip(&keys).zip(&tiles) {
            let t = &self.targets[k];
            let ch = cam.color.channels();
            let mut pixels = Vec::with_capacity((cam.width * cam.height) as usize * ch);
            if self.coverage_only {
                pixels.resize((cam.width * cam.height) as usize * ch, 0);
            } else {
                let view = t.buffer.slice(..).get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
                for row in view.chunks_exact(t.padded_row as usize).take(cam.height as usize) {
                    match cam.color {
                        ColorMode::Gray => pixels.extend_from_slice(&row[..cam.width as usize]),
                        ColorMode::Rgb => {
                            for px in row[..cam.width as usize * 4].chunks_exact(4) {
                                pixels.extend_from_slice(&px[..3]);
                            }
                        }
                    }
                }
            }
            t.buffer.unmap();
            for tile in cam_tiles {
                let buffer = self.tiles_buffer(tile.buffer);
                {
                    let view = buffer
                        .slice(..tile.bytes)
                        .get_mapped_range()
                        .map_err(|e| RenderError::Readback(e.to_string()))?;
                    composite(&mut pixels, cam, tile, &view, self.coverage_only);
                }
                buffer.unmap();
            }
            frames.push(Frame { width: cam.width, height: cam.height, color: cam.color, pixels, truth });
        }
        Ok(frames)
    }

    #[allow(clippy::too_many_arguments)] // the camera, its slot, the instant, and the call's tile counter
    fn encode_camera(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        cam: &Camera,
        index: usize,
        own: &BodyPose,
        intruders: &[IntruderPose],
        t_s: f64,
        next_buffer: &mut usize,
    ) -> (FrameTruth, Vec<TileDraw>) {
        self.target(cam.width, cam.height, cam.color, index);
        let pose = cam.pose(own);
        let h_agl = self.ground_down_m - pose.position_ned_m.z;
        let gray = cam.color == ColorMode::Gray;
        let scene = &self.scene;
        let (zenith, horizon_rgb, sun_rgb) = scene.sky_colors();
        let sun = scene.sun_ned();
        let sun_up = sun_rgb_light(scene.sun_elevation_deg);
        let ned_from_cam = pose.cam_from_ned.transpose();
        let k = &cam.intrinsics;
        let period = scene.terrain_texel_m * TERRAIN_SIZE as f64;
        let frac = |x: f64, p: f64| x.rem_euclid(p) / p;
        // Seeded offsets keep the texture tiles' seams away from the scenario origin.
        let (n, e) = (pose.position_ned_m.x + self.offset_m[0], pose.position_ned_m.y + self.offset_m[1]);
        let cloud_period = CLOUD_TEXEL_M * CLOUD_SIZE as f64;
        let (a_max, c_lit, c_dark) = scene.clouds.contrast.shading();
        let bg_uniform = uniform(
            &self.device,
            &[
                v4(ned_from_cam.column(0).into(), 0.0),
                v4(ned_from_cam.column(1).into(), 0.0),
                v4(ned_from_cam.column(2).into(), 0.0),
                [k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32],
                v4(sun, 0.53f64.to_radians().cos()),
                [frac(e, period) as f32, frac(n, period) as f32, h_agl.max(0.01) as f32, EARTH_RADIUS_M as f32],
                [frac(e, 16.0 * period) as f32, frac(n, 16.0 * period) as f32, scene.terrain_texel_m as f32, 0.0],
                [
                    (scene.clouds.base_agl_m - h_agl) as f32,
                    (1.0 - scene.clouds.coverage) as f32,
                    a_max,
                    cloud_period as f32,
                ],
                [frac(e, cloud_period) as f32, frac(n, cloud_period) as f32, c_lit, c_dark],
                rgb4(zenith, scene.extinction_per_m() as f32),
                rgb4(horizon_rgb, if gray { 1.0 } else { 0.0 }),
                rgb4(sun_rgb, sun_up),
                [k.fx as f32, self.clouds.fade_per_m() as f32, period as f32, truth::horizon_dip_rad(h_agl) as f32],
                [cam.width as f32, cam.height as f32, 0.0, 0.0],
            ],
        );
        let clouds_on = a_max > 0.0 && scene.clouds.coverage > 0.0;
        let hc = scene.clouds.base_agl_m - h_agl;
        let sky_variant = usize::from(clouds_on && hc > 0.0);
        let ground_variant = 2 + usize::from(clouds_on && hc < 0.0);
        let bg_bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.bg_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: bg_uniform.as_entire_binding() },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(if gray {
                        &self.terrain_gray_view
                    } else {
                        &self.terrain_view
                    }),
                },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(&self.cloud_view) },
                wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::Sampler(&self.sampler) },
            ],
        });

        // Intruders: truth, and a tile for each one in view, far to near.
        let mut truths = Vec::with_capacity(intruders.len());
        let mut draws = Vec::new();
        for intr in intruders {
            let placement = truth::place(cam, &pose, intr, &self.mesh, NEAR_M);
            let tau = self.clouds.transmittance(&pose.position_ned_m, &intr.position_ned_m, h_agl);
            let t = truth::intruder_truth(
                cam,
                &pose,
                intr,
                &self.mesh,
                &placement,
                h_agl,
                tau,
                self.scene.extinction_per_m(),
            );
            if t.in_view && !t.occluded_by_ground && tau > 0.0 {
                draws.push((truths.len(), placement, t.haze, tau, t.range_m));
            }
            truths.push(t);
        }
        draws.sort_by(|a, b| b.4.total_cmp(&a.4));
        let mut tiles = Vec::with_capacity(draws.len());
        for (slot, (index, placement, haze, tau, _)) in draws.iter().enumerate() {
            let tile =
                self.encode_tile(slot, *next_buffer, encoder, cam, &pose, placement, *haze, *tau, horizon_rgb, sun_rgb);
            *next_buffer += 1;
            truths[*index].supersample = tile.s;
            tiles.push(tile);
        }

        let target = &self.targets[&(cam.width, cam.height, cam.color, index)];
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            if !self.coverage_only {
                pass.set_bind_group(0, &bg_bind, &[]);
                pass.set_pipeline(&self.bg[sky_variant][usize::from(!gray)]);
                pass.draw(0..3 * HORIZON_RING, 0..1);
                pass.set_pipeline(&self.bg[ground_variant][usize::from(!gray)]);
                pass.draw(0..3 * HORIZON_RING, 0..1);
            }
        }

        let truth = FrameTruth::new(cam, &pose, t_s, h_agl, truths);
        (truth, tiles)
    }

    /// Draws one intruder into its own supersampled tile and queues the
    /// tile's readback; returns what the CPU resolve needs.
    #[allow(clippy::too_many_arguments)]
    fn encode_tile(
        &mut self,
        slot: usize,
        buffer: usize,
        encoder: &mut wgpu::CommandEncoder,
        cam: &Camera,
        pose: &crate::camera::CameraPose,
        placement: &truth::Placement,
        haze: f64,
        tau: f64,
        haze_rgb: [f32; 3],
        sun_rgb: [f32; 3],
    ) -> TileDraw {
        // The tile: the projected bounds, one pixel of margin, clipped to the image.
        let (w, h) = (f64::from(cam.width), f64::from(cam.height));
        let (x0, y0, x1, y1) = match placement.bbox_px {
            Some(b) => (
                (b[0] - 1.0).floor().max(0.0),
                (b[1] - 1.0).floor().max(0.0),
                (b[2] + 2.0).ceil().min(w),
                (b[3] + 2.0).ceil().min(h),
            ),
            None => (0.0, 0.0, w, h),
        };
        let (tw, th) = ((x1 - x0).max(1.0) as u32, (y1 - y0).max(1.0) as u32);
        let limits = self.device.limits();
        let s = tile_supersample(tw, th, limits.max_texture_dimension_2d, limits.max_buffer_size);
        // Tile textures persist across frames, sized in 64-texel steps (one set
        // per intruder drawn): allocating them per frame costs more than drawing.
        // The samples form a grid rotated by TILE_GRID_RAD against the pixels:
        // a thin straight part (a wing edge-on, a strut) then crosses sample
        // rows at an angle and its coverage grows smoothly with its width,
        // where an aligned grid steps by whole rows. The texture holds the
        // rotated grid over the whole tile window.
        let (sin, cos) = TILE_GRID_RAD.sin_cos();
        let (twf, thf, sf) = (f64::from(tw), f64::from(th), f64::from(s));
        let used_w = (sf * (twf * cos + thf * sin)).ceil() as u32 + 2;
        let used_h = (sf * (twf * sin + thf * cos)).ceil() as u32 + 2;
        // Grid centre ↔ window centre (pixel edges at ±0.5 around OpenCV centres).
        let (ou, ov) = (x0 - 0.5 + twf / 2.0, y0 - 0.5 + thf / 2.0);
        let (a0, b0) = (f64::from(used_w) / 2.0, f64::from(used_h) / 2.0);
        // Homogeneous image (U, V, z) → texel (A, B): s R(−θ) ((U, V) − o z) + (a0, b0) z.
        let map_a = [sf * cos, sf * sin, -sf * (cos * ou + sin * ov) + a0];
        let map_b = [-sf * sin, sf * cos, -sf * (-sin * ou + cos * ov) + b0];
        let bucket = (used_w.div_ceil(64) * 64, used_h.div_ceil(64) * 64, slot);
        let device = &self.device;
        let tile = self.tiles.entry(bucket).or_insert_with(|| {
            let size = wgpu::Extent3d { width: bucket.0, height: bucket.1, depth_or_array_layers: 1 };
            let make = |format, usage| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("intruder tile"),
                    size,
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
            };
            let color = make(
                wgpu::TextureFormat::Rgba8Unorm,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            );
            let depth = make(wgpu::TextureFormat::Depth32Float, wgpu::TextureUsages::RENDER_ATTACHMENT);
            (color.create_view(&Default::default()), depth.create_view(&Default::default()), color)
        });
        let (color_view, depth_view, color_texture) = (tile.0.clone(), tile.1.clone(), tile.2.clone());

        let r = placement.cam_from_body;
        let p = placement.position_cam_m;
        let k = &cam.intrinsics;
        let sun_cam = pose.cam_from_ned * self.scene.sun_ned();
        let up_cam = pose.cam_from_ned * Vector3::new(0.0, 0.0, -1.0);
        // Depth range hugging the aircraft: with a fixed 0.25 m near plane a
        // 32-bit depth buffer resolves only ~1 m at 2 km, and its surfaces
        // would fight (the far-target flicker the thesis's FlightGear had not).
        // (In depth along the optical axis, not range: off-axis they differ.)
        let radius = self.mesh_radius_m;
        let near = (p.z - radius - 1.0).max(NEAR_M);
        let far = p.z.max(NEAR_M) + radius + 1.0;
        let direct = 0.8 * f64::from(sun_rgb_light(self.scene.sun_elevation_deg));
        let u = uniform(
            &self.device,
            &[
                v4(r.row(0).transpose(), p.x),
                v4(r.row(1).transpose(), p.y),
                v4(r.row(2).transpose(), p.z),
                [k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32],
                [map_a[0] as f32, map_a[1] as f32, map_a[2] as f32, used_w as f32],
                [map_b[0] as f32, map_b[1] as f32, map_b[2] as f32, used_h as f32],
                [near as f32, far as f32, 0.0, 0.0],
                v4(sun_cam, 0.38),
                v4(up_cam, direct),
                rgb4(sun_rgb, 0.0),
            ],
        );
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.intr.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: u.as_entire_binding() }],
        });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("intruder tile"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_viewport(0.0, 0.0, used_w as f32, used_h as f32, 0.0, 1.0);
            pass.set_pipeline(&self.intr);
            pass.set_bind_group(0, &bind, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..));
            pass.draw(0..self.vertex_count, 0..1);
        }
        // The tile's texels come back with the frame; the CPU resolves them
        // (box filter), hazes, dims and blends them into the image.
        let padded_row = (used_w * 4).div_ceil(256) * 256;
        let bytes = u64::from(padded_row) * u64::from(used_h);
        if self.tile_buffers.len() <= buffer {
            self.tile_buffers.resize_with(buffer + 1, || None);
        }
        let fits = self.tile_buffers[buffer].as_ref().is_some_and(|b| b.size() >= bytes);
        if !fits {
            self.tile_buffers[buffer] = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("intruder tile readback"),
                size: bytes.next_power_of_two().max(4096),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let target = self.tiles_buffer(buffer);
        encoder.copy_texture_to_buffer(
            color_texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: target,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row),
                    rows_per_image: None,
                },
            },
            wgpu::Extent3d { width: used_w, height: used_h, depth_or_array_layers: 1 },
        );
        TileDraw {
            x0: x0 as u32,
            y0: y0 as u32,
            tw,
            th,
            s,
            grid_w: used_w,
            grid_h: used_h,
            origin: [ou, ov],
            haze: haze as f32,
            tau: tau as f32,
            haze_rgb,
            buffer,
            bytes,
            padded_row: padded_row as usize,
        }
    }

    fn tiles_buffer(&self, index: usize) -> &wgpu::Buffer {
        self.tile_buffers[index].as_ref().unwrap_or_else(|| unreachable!("tile buffer {index} is made before use"))
    }
}

/// Direct sunlight on a horizontal surface relative to a high sun.
fn sun_rgb_light(sun_elevation_deg: f64) -> f32 {
    (0.45 + 0.75 * sun_elevation_deg.max(0.0).to_radians().sin()) as f32
}

/// One intruder tile to resolve on the CPU after readback.
struct TileDraw {
    /// The tile's window of the image (pixels) and its supersampling.
    x0: u32,
    y0: u32,
    tw: u32,
    th: u32,
    s: u32,
    /// The rotated sample grid: its texture size and the window centre it is centred on.
    grid_w: u32,
    grid_h: u32,
    origin: [f64; 2],
    haze: f32,
    tau: f32,
    haze_rgb: [f32; 3],
    buffer: usize,
    bytes: u64,
    padded_row: usize,
}

/// Resolves a tile into the image: the box filter over each pixel's s×s
/// texels gives its exact coverage (to 1/s²) and premultiplied colour; haze
/// by range, the cloud in front, then "over" the background. Coverage mode
/// writes the coverage itself.
fn composite(pixels: &mut [u8], cam: &Camera, tile: &TileDraw, texels: &[u8], coverage_only: bool) {
    let ch = cam.color.channels();
    let w = cam.width as usize;
    let (tw, th) = (tile.tw as usize, tile.th as usize);
    // Each sample (texel centre) goes to the pixel it lies in; a pixel's value
    // is the mean of its samples (about s² of them, counted, not assumed).
    let mut acc = vec![[0u32; 5]; tw * th];
    let (sin, cos) = TILE_GRID_RAD.sin_cos();
    let inv_s = 1.0 / f64::from(tile.s);
    let (a0, b0) = (f64::from(tile.grid_w) / 2.0, f64::from(tile.grid_h) / 2.0);
    let (left, top) = (f64::from(tile.x0) - 0.5, f64::from(tile.y0) - 0.5);
    for b in 0..tile.grid_h as usize {
        let db = (b as f64 + 0.5 - b0) * inv_s;
        let row = &texels[b * tile.padded_row..b * tile.padded_row + tile.grid_w as usize * 4];
        for (a, px) in row.chunks_exact(4).enumerate() {
            let da = (a as f64 + 0.5 - a0) * inv_s;
            let u = tile.origin[0] + cos * da - sin * db - left;
            let v = tile.origin[1] + sin * da + cos * db - top;
            if u < 0.0 || v < 0.0 {
                continue;
            }
            let (i, j) = (u as usize, v as usize);
            if i >= tw || j >= th {
                continue;
            }
            let cell = &mut acc[j * tw + i];
            for c in 0..4 {
                cell[c] += u32::from(px[c]);
            }
            cell[4] += 1;
        }
    }
    for j in 0..th {
        for i in 0..tw {
            let cell = acc[j * tw + i];
            if cell[3] == 0 || cell[4] == 0 {
                continue;
            }
            let n = cell[4] as f32 * 255.0;
            let a = cell[3] as f32 / n;
            let at = ((tile.y0 as usize + j) * w + tile.x0 as usize + i) * ch;
            if coverage_only {
                pixels[at..at + ch].fill((a * 255.0 + 0.5) as u8);
                continue;
            }
            let k = tile.haze;
            let rgb = [0, 1, 2].map(|c| (cell[c] as f32 / n * (1.0 - k) + tile.haze_rgb[c] * k * a) * tile.tau);
            let cover = a * tile.tau;
            let blend = |src: f32, dst: u8| {
                ((src + f32::from(dst) / 255.0 * (1.0 - cover)) * 255.0 + 0.5).clamp(0.0, 255.0) as u8
            };
            match cam.color {
                ColorMode::Gray => {
                    let l = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2];
                    pixels[at] = blend(l, pixels[at]);
                }
                ColorMode::Rgb => {
                    for c in 0..3 {
                        pixels[at + c] = blend(rgb[c], pixels[at + c]);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_supersampling_stays_within_the_device_limits() {
        let (dim, bytes) = (16_384, 1u64 << 28);
        assert_eq!(tile_supersample(5, 3, dim, bytes), MAX_SUPERSAMPLE);
        assert_eq!(tile_supersample(100, 100, dim, bytes), MIN_SUPERSAMPLE);
        // An intruder over the whole fg2200 frame: 4×4 would need a 512 MB readback.
        assert_eq!(tile_supersample(2200, 1100, dim, bytes), 3);
        // A small texture limit: the rotated grid's side, not the tile's, counts.
        assert_eq!(tile_supersample(1000, 1000, 4096, u64::MAX), 3);
        assert_eq!(tile_supersample(10_000, 10_000, 4096, u64::MAX), 1);
    }
}
