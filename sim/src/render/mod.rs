//! Off-screen wgpu renderer for the 64×64 front camera.
//!
//! The cameras of a batch render in turn into one 64×64 target, each pass copied into its
//! slot of one buffer, all in one submission with one readback. Headless: no window, no display. Mesa's
//! software Vulkan driver (lavapipe) draws by default, GPU or not, so that pixels are the same
//! on every machine; a hardware adapter is an explicit choice (see [`adapter`]).

pub mod adapter;
mod device;
mod error;
pub mod mesh;

pub use adapter::{AdapterChoice, AdapterRecord};
pub use device::{adapter_choice, gpu, set_adapter_choice, Gpu};
pub use error::RenderError;

use crate::lighting::Light;
use crate::scenario::CameraConfig;
use bytemuck::{Pod, Zeroable};
use glam::{Quat, Vec3};
use mesh::{Chunk, SceneMesh, Vertex};
use std::sync::Arc;

/// Side of the square camera image in pixels.
pub const IMAGE_SIZE: u32 = 64;
/// Bytes of one RGB observation (HWC, u8).
pub const IMAGE_BYTES: usize = (IMAGE_SIZE * IMAGE_SIZE * 3) as usize;
const NEAR_M: f32 = 0.1;
const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Mesa's drivers complain on stderr when `XDG_RUNTIME_DIR` is unset, as it is on servers and
/// in containers. A program should call this first thing, before it starts threads.
pub fn prepare_headless_environment() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
        let dir = std::env::temp_dir().join(format!("sim-runtime-{user}"));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

/// Where one camera is and what light it sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    /// Chassis pose in the render world.
    pub body_translation: [f32; 3],
    pub body_rotation: [f32; 4],
    /// Camera mount relative to the chassis' centre of gravity (chassis frame, x forward, y up).
    pub mount: [f32; 3],
    pub light: Light,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_proj: [[f32; 4]; 4],
    inv_view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    sun_dir: [f32; 4],
    sun: [f32; 4],
    ambient: [f32; 4],
    sky_zenith: [f32; 4],
    sky_horizon: [f32; 4],
    /// The camera's forward direction and, in w, the headlights' strength.
    headlight: [f32; 4],
}

fn rgb1(c: [f32; 3]) -> [f32; 4] {
    [c[0], c[1], c[2], 1.0]
}

impl CameraUniform {
    fn new(cfg: &CameraConfig, view: &CameraView) -> CameraUniform {
        let rot = Quat::from_array(view.body_rotation);
        let eye = Vec3::from_array(view.body_translation) + rot * Vec3::from_array(view.mount);
        let pitch = (cfg.pitch_down_deg as f32).to_radians();
        let dir = rot * Vec3::new(pitch.cos(), -pitch.sin(), 0.0);
        let up = rot * Vec3::new(pitch.sin(), pitch.cos(), 0.0);
        let far = cfg.far_m as f32;
        // wgpu's clip space is Direct3D's: depth in [0, 1], y up.
        let proj = glam::camera::rh::proj::directx::perspective(
            (cfg.fov_deg as f32).to_radians(),
            1.0,
            NEAR_M,
            far,
        );
        let view_proj = proj * glam::camera::rh::view::look_to_mat4(eye, dir, up);
        let l = &view.light;
        CameraUniform {
            view_proj: view_proj.to_cols_array_2d(),
            inv_view_proj: view_proj.inverse().to_cols_array_2d(),
            eye: [eye.x, eye.y, eye.z, far],
            sun_dir: rgb1(l.sun_dir),
            sun: rgb1(l.sun),
            ambient: rgb1(l.ambient),
            sky_zenith: rgb1(l.sky_zenith),
            sky_horizon: rgb1(l.sky_horizon),
            headlight: {
                let ahead = rot * Vec3::X;
                [ahead.x, ahead.y, ahead.z, l.headlights]
            },
        }
    }
}

/// Renders batches of up to `capacity` cameras of one scene.
pub struct Renderer {
    gpu: Arc<Gpu>,
    camera: CameraConfig,
    capacity: usize,
    uniform_stride: u64,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    scene_pipeline: wgpu::RenderPipeline,
    sky_pipeline: wgpu::RenderPipeline,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    chunks: Vec<Chunk>,
    colour_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    /// The one 64×64 target every camera draws into in turn, at the same pixel coordinates:
    /// tiles of a shared atlas put each camera's triangles at another offset, and the
    /// rasteriser's fixed-point snapping then drew some edge pixels differently from a lone
    /// camera's frame.
    frame: wgpu::Texture,
    readback: wgpu::Buffer,
    bytes_per_row: u32,
    staging: Vec<u8>,
}

impl Renderer {
    pub fn new(
        scene: &SceneMesh,
        camera: &CameraConfig,
        capacity: usize,
    ) -> Result<Renderer, RenderError> {
        let gpu = gpu()?;
        let device = &gpu.device;
        let capacity = capacity.max(1);
        let (width, height) = (IMAGE_SIZE, IMAGE_SIZE);
        let align = device.limits().min_uniform_buffer_offset_alignment as u64;
        let uniform_stride = (std::mem::size_of::<CameraUniform>() as u64).div_ceil(align) * align;

        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cameras"),
            size: uniform_stride * capacity as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(
                        std::mem::size_of::<CameraUniform>() as u64
                    ),
                },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &uniforms,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<CameraUniform>() as u64),
                }),
            }],
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4],
        };
        let make_pipeline = |vs: &str,
                             fs: &str,
                             buffers: &[Option<wgpu::VertexBufferLayout>],
                             depth_write: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(if depth_write {
                        wgpu::CompareFunction::Less
                    } else {
                        wgpu::CompareFunction::LessEqual
                    }),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(COLOUR_FORMAT.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let scene_pipeline = make_pipeline("vs_scene", "fs_scene", &[Some(vertex_layout)], true);
        let sky_pipeline = make_pipeline("vs_sky", "fs_sky", &[], false);

        use wgpu::util::DeviceExt;
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("scene vertices"),
            contents: bytemuck::cast_slice(&scene.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("scene indices"),
            contents: bytemuck::cast_slice(&scene.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let target = |label: &str, format: wgpu::TextureFormat, usage: wgpu::TextureUsages| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let frame = target(
            "frame",
            COLOUR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = target(
            "depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let bytes_per_row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes_per_row as u64 * height as u64 * capacity as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Renderer {
            camera: camera.clone(),
            capacity,
            uniform_stride,
            uniforms,
            bind_group,
            scene_pipeline,
            sky_pipeline,
            vertices,
            indices,
            chunks: scene.chunks.clone(),
            colour_view: frame.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            frame,
            readback,
            bytes_per_row,
            staging: vec![0; uniform_stride as usize * capacity],
            gpu,
        })
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.gpu.adapter_info
    }

    /// Renders every view into `out[i]` (64×64×3 RGB, row-major from the top-left).
    pub fn render(&mut self, views: &[CameraView], out: &mut [Vec<u8>]) -> Result<(), RenderError> {
        assert!(
            views.len() <= self.capacity,
            "batch larger than the renderer's capacity"
        );
        assert_eq!(views.len(), out.len());
        if views.is_empty() {
            return Ok(());
        }
        let mut draws: Vec<Vec<std::ops::Range<u32>>> = Vec::with_capacity(views.len());
        for (i, view) in views.iter().enumerate() {
            let u = CameraUniform::new(&self.camera, view);
            draws.push(visible_ranges(
                &self.chunks,
                &u.view_proj,
                Vec3::new(u.eye[0], u.eye[1], u.eye[2]),
            ));
            let at = i * self.uniform_stride as usize;
            self.staging[at..at + std::mem::size_of::<CameraUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&u));
        }
        let gpu = &self.gpu;
        gpu.queue.write_buffer(
            &self.uniforms,
            0,
            &self.staging[..views.len() * self.uniform_stride as usize],
        );
        let mut encoder = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        for (i, ranges) in draws.iter().enumerate() {
            self.draw_camera(&mut encoder, i, ranges);
            self.copy_frame_to_readback(&mut encoder, i);
        }
        let submission = gpu.queue.submit([encoder.finish()]);
        let used = self.frame_bytes() * views.len() as u64;
        let slice = self.readback.slice(..used);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        gpu.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission),
                timeout: None,
            })
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            self.copy_tiles(&data, out);
        }
        self.readback.unmap();
        Ok(())
    }

    /// Queues camera `i`'s pass: clear, the visible scene chunks, then the sky where nothing
    /// was drawn (depth still at the far plane).
    fn draw_camera(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        i: usize,
        ranges: &[std::ops::Range<u32>],
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("camera"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &self.colour_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        let size = IMAGE_SIZE as f32;
        pass.set_viewport(0.0, 0.0, size, size, 0.0, 1.0);
        pass.set_scissor_rect(0, 0, IMAGE_SIZE, IMAGE_SIZE);
        pass.set_vertex_buffer(0, self.vertices.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.set_bind_group(
            0,
            &self.bind_group,
            &[(i as u64 * self.uniform_stride) as u32],
        );
        pass.set_pipeline(&self.scene_pipeline);
        for range in ranges {
            pass.draw_indexed(range.clone(), 0, 0..1);
        }
        pass.set_pipeline(&self.sky_pipeline);
        pass.draw(0..3, 0..1);
    }

    /// Bytes of one camera's frame in the readback buffer.
    fn frame_bytes(&self) -> u64 {
        self.bytes_per_row as u64 * IMAGE_SIZE as u64
    }

    /// Queues the copy of the frame just drawn into camera `i`'s slot of the readback buffer.
    fn copy_frame_to_readback(&self, encoder: &mut wgpu::CommandEncoder, i: usize) {
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.frame,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: self.frame_bytes() * i as u64,
                    bytes_per_row: Some(self.bytes_per_row),
                    rows_per_image: None,
                },
            },
            wgpu::Extent3d {
                width: IMAGE_SIZE,
                height: IMAGE_SIZE,
                depth_or_array_layers: 1,
            },
        );
    }

    fn copy_tiles(&self, data: &[u8], out: &mut [Vec<u8>]) {
        for (i, image) in out.iter_mut().enumerate() {
            image.resize(IMAGE_BYTES, 0);
            let frame = &data[(self.frame_bytes() * i as u64) as usize..];
            for row in 0..IMAGE_SIZE as usize {
                let src = &frame[row * self.bytes_per_row as usize..][..IMAGE_SIZE as usize * 4];
                let dst = &mut image[row * IMAGE_SIZE as usize * 3..][..IMAGE_SIZE as usize * 3];
                for (d, s) in dst.chunks_exact_mut(3).zip(src.chunks_exact(4)) {
                    d.copy_from_slice(&s[..3]);
                }
            }
        }
    }
}

/// Index ranges of the chunks inside the view frustum, nearest first and the ground last:
/// front-to-back order lets the rasteriser's early depth test skip hidden fragments.
fn visible_ranges(
    chunks: &[Chunk],
    view_proj: &[[f32; 4]; 4],
    eye: Vec3,
) -> Vec<std::ops::Range<u32>> {
    let m = glam::Mat4::from_cols_array_2d(view_proj);
    let (r0, r1, r2, r3) = (m.row(0), m.row(1), m.row(2), m.row(3));
    // Gribb–Hartmann planes for a [0, 1] depth range: left, right, bottom, top, near, far.
    let planes = [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2];
    let mut visible: Vec<(f32, std::ops::Range<u32>)> = chunks
        .iter()
        .filter(|c| {
            c.radius.is_infinite()
                || planes.iter().all(|p| {
                    let n = p.truncate();
                    n.dot(Vec3::from_array(c.centre)) + p.w > -c.radius * n.length()
                })
        })
        .map(|c| {
            let distance = if c.radius.is_infinite() {
                f32::INFINITY
            } else {
                eye.distance(Vec3::from_array(c.centre))
            };
            (distance, c.first_index..c.first_index + c.index_count)
        })
        .collect();
    visible.sort_by(|a, b| a.0.total_cmp(&b.0));
    visible.into_iter().map(|(_, r)| r).collect()
}
