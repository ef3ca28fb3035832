//! The 3D viewport's renderer: two instanced pipelines (sphere impostors and thick line segments, WGSL in
//! shaders/) drawn into an offscreen colour + depth target. The app hands the target to egui as a native
//! texture; tests read it back on the CPU (Mesa's lavapipe where there is no GPU).
//!
//! Everything is one draw call per pipeline, whatever the particle count: instance buffers grow to the
//! largest frame seen and are rewritten in place.

use eframe::wgpu;
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

/// One sphere as the shader reads it (32 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SphereInstance {
    pub centre: [f32; 3],
    pub radius: f32,
    /// Linear RGBA.
    pub colour: [f32; 4],
}

/// One line segment as the shader reads it (48 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineInstance {
    pub a: [f32; 3],
    /// Width [px].
    pub width: f32,
    pub b: [f32; 3],
    /// 1.0: carried by the container (drawn magnified), 0.0: fixed in the world.
    pub carried: f32,
    pub colour: [f32; 4],
}

/// The camera block of shaders/common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CameraUniform {
    pub view: [[f32; 4]; 4],
    pub proj: [[f32; 4]; 4],
    pub carried: [[f32; 4]; 4],
    pub light: [f32; 4],
    pub viewport: [f32; 4],
}

impl CameraUniform {
    pub fn new(view: Mat4, proj: Mat4, carried: Mat4, size: [u32; 2]) -> Self {
        // a light over the viewer's right shoulder, fixed to the camera
        let light = Vec3::new(0.4, 0.6, 0.7).normalize();
        CameraUniform {
            view: view.to_cols_array_2d(),
            proj: proj.to_cols_array_2d(),
            carried: carried.to_cols_array_2d(),
            light: [light.x, light.y, light.z, 0.0],
            viewport: [size[0] as f32, size[1] as f32, 0.0, 0.0],
        }
    }
}

/// The colouring of spheres drawn from a device buffer (the `Colouring` block of
/// shaders/spheres_device.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct DeviceColouring {
    /// The value at the map's start, 1 / the range, the quantity (0 speed, 1 height), 0.
    pub range: [f32; 4],
    /// The colour map at 16 even steps (linear RGB, alpha 1).
    pub table: [[f32; 4]; 16],
}

/// Spheres that live in a device buffer (the GPU engine's `ParticleGpu` array), drawn in place.
pub struct DeviceSpheres<'a> {
    pub buffer: &'a wgpu::Buffer,
    pub count: u32,
    pub colouring: DeviceColouring,
}

/// What one frame draws.
pub struct Frame<'a> {
    pub camera: CameraUniform,
    pub spheres: &'a [SphereInstance],
    /// Spheres drawn from a device buffer (besides `spheres`, usually empty then).
    pub device_spheres: Option<DeviceSpheres<'a>>,
    pub lines: &'a [LineInstance],
    /// Lines drawn over everything else (not depth-tested): the force network.
    pub overlay: &'a [LineInstance],
    /// Linear RGBA.
    pub background: [f64; 4],
}

/// The WGSL sources, with the shared camera block prepended to each.
pub fn shader_source(name: &str) -> String {
    let common = include_str!("../../shaders/common.wgsl");
    let body = match name {
        "spheres" => include_str!("../../shaders/spheres.wgsl"),
        "lines" => include_str!("../../shaders/lines.wgsl"),
        // the device variant reuses the impostor's vertex and fragment code
        "spheres_device" => return format!("{common}\n{}\n{}", include_str!("../../shaders/spheres.wgsl"), include_str!("../../shaders/spheres_device.wgsl")),
        other => panic!("no shader {other}"),
    };
    format!("{common}\n{body}")
}

pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// The format egui reads the frame in: egui composes in gamma space (its own colours and targets are
/// sRGB-encoded values in Unorm), so it must take the target's stored sRGB bytes as they are; read
/// through the sRGB format they came out decoded to linear and showed far too dark (a background of
/// linear 0.03 drawn as 8/255 instead of 48/255).
const DISPLAY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

struct Target {
    size: [u32; 2],
    colour: wgpu::Texture,
    colour_view: wgpu::TextureView,
    /// The same texels read as plain Unorm, for egui (see [`DISPLAY_FORMAT`]).
    display_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

/// A growable instance buffer.
struct Instances {
    buffer: wgpu::Buffer,
    capacity: usize,
    stride: usize,
    label: &'static str,
}

impl Instances {
    fn new(device: &wgpu::Device, stride: usize, label: &'static str) -> Self {
        let capacity = 1024;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: (capacity * stride) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Instances { buffer, capacity, stride, label }
    }

    fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, bytes: &[u8]) {
        let n = bytes.len() / self.stride;
        if n > self.capacity {
            self.capacity = n.next_power_of_two();
            self.buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size: (self.capacity * self.stride) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
        }
        if !bytes.is_empty() {
            queue.write_buffer(&self.buffer, 0, bytes);
        }
    }
}

pub struct SceneRenderer {
    spheres: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    overlay: wgpu::RenderPipeline,
    /// Made on the first frame with device spheres (a storage buffer read in the vertex stage).
    device_spheres: Option<DevicePipeline>,
    camera_layout: wgpu::BindGroupLayout,
    camera: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    sphere_buf: Instances,
    line_buf: Instances,
    overlay_buf: Instances,
    target: Option<Target>,
}

impl SceneRenderer {
    pub fn new(device: &wgpu::Device) -> Self {
        let camera = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("camera"),
            contents: bytemuck::bytes_of(&CameraUniform::new(Mat4::IDENTITY, Mat4::IDENTITY, Mat4::IDENTITY, [1, 1])),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: camera.as_entire_binding() }],
        });
        let pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some("viewport"), bind_group_layouts: &[Some(&layout)], immediate_size: 0 });
        let pipeline = |name: &str, vs: &str, fs: &str, stride: usize, attributes: &[wgpu::VertexAttribute], depth: Depth| {
            let buffers = [Some(wgpu::VertexBufferLayout { array_stride: stride as u64, step_mode: wgpu::VertexStepMode::Instance, attributes })];
            impostor_pipeline(device, &pipeline_layout, (name, vs, fs), &buffers, depth)
        };
        let spheres = pipeline(
            "spheres",
            "vs_sphere",
            "fs_sphere",
            std::mem::size_of::<SphereInstance>(),
            &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32, 2 => Float32x4],
            Depth::Tested,
        );
        let line_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32, 2 => Float32x3, 3 => Float32, 4 => Float32x4];
        let lines = pipeline("lines", "vs_line", "fs_line", std::mem::size_of::<LineInstance>(), &line_attributes, Depth::Tested);
        let overlay = pipeline("lines", "vs_line", "fs_line", std::mem::size_of::<LineInstance>(), &line_attributes, Depth::Over);
        SceneRenderer {
            spheres,
            lines,
            overlay,
            device_spheres: None,
            camera_layout: layout,
            camera,
            bind_group,
            sphere_buf: Instances::new(device, std::mem::size_of::<SphereInstance>(), "spheres"),
            line_buf: Instances::new(device, std::mem::size_of::<LineInstance>(), "lines"),
            overlay_buf: Instances::new(device, std::mem::size_of::<LineInstance>(), "overlay lines"),
            target: None,
        }
    }

    /// Draws a frame into the offscreen target (made anew when the size changes); returns whether the
    /// target was made anew (its texture must then be registered with egui again).
    pub fn render(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, size: [u32; 2], frame: &Frame) -> bool {
        let size = [size[0].max(1), size[1].max(1)];
        let remade = self.target.as_ref().is_none_or(|t| t.size != size);
        if remade {
            let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
            let texture = |label, format, usage, view_formats| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: extent,
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats,
                })
            };
            let colour = texture(
                "viewport colour",
                COLOUR_FORMAT,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_SRC,
                &[DISPLAY_FORMAT],
            );
            let depth = texture("viewport depth", DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT, &[]);
            let display_view = colour.create_view(&wgpu::TextureViewDescriptor { format: Some(DISPLAY_FORMAT), ..Default::default() });
            self.target = Some(Target {
                size,
                colour_view: colour.create_view(&Default::default()),
                display_view,
                depth_view: depth.create_view(&Default::default()),
                colour,
            });
        }
        queue.write_buffer(&self.camera, 0, bytemuck::bytes_of(&frame.camera));
        self.sphere_buf.write(device, queue, bytemuck::cast_slice(frame.spheres));
        self.line_buf.write(device, queue, bytemuck::cast_slice(frame.lines));
        self.overlay_buf.write(device, queue, bytemuck::cast_slice(frame.overlay));
        let device_bind = frame.device_spheres.as_ref().map(|d| self.device_spheres_bind(device, queue, d));
        let target = self.target.as_ref().expect("target made above");
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("viewport") });
        {
            let [r, g, b, a] = frame.background;
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("viewport"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.colour_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }), store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            if !frame.lines.is_empty() {
                pass.set_pipeline(&self.lines);
                pass.set_vertex_buffer(0, self.line_buf.buffer.slice(..));
                pass.draw(0..6, 0..frame.lines.len() as u32);
            }
            if !frame.spheres.is_empty() {
                pass.set_pipeline(&self.spheres);
                pass.set_vertex_buffer(0, self.sphere_buf.buffer.slice(..));
                pass.draw(0..6, 0..frame.spheres.len() as u32);
            }
            if let (Some(bind), Some(d), Some(p)) = (&device_bind, &frame.device_spheres, &self.device_spheres) {
                pass.set_pipeline(&p.pipeline);
                pass.set_bind_group(1, bind, &[]);
                pass.draw(0..6, 0..d.count);
            }
            if !frame.overlay.is_empty() {
                pass.set_pipeline(&self.overlay);
                pass.set_vertex_buffer(0, self.overlay_buf.buffer.slice(..));
                pass.draw(0..6, 0..frame.overlay.len() as u32);
            }
        }
        queue.submit([encoder.finish()]);
        remade
    }

    /// The pipeline and bind group of device spheres for this frame (the buffer may change between
    /// frames: a refill makes a new engine).
    fn device_spheres_bind(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, d: &DeviceSpheres) -> wgpu::BindGroup {
        let p = self.device_spheres.get_or_insert_with(|| DevicePipeline::new(device, &self.camera_layout));
        queue.write_buffer(&p.colouring, 0, bytemuck::bytes_of(&d.colouring));
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("device spheres"),
            layout: &p.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: d.buffer.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: p.colouring.as_entire_binding() },
            ],
        })
    }

    /// The target's view for egui, in [`DISPLAY_FORMAT`] (after a [`Self::render`]).
    pub fn view(&self) -> Option<&wgpu::TextureView> {
        self.target.as_ref().map(|t| &t.display_view)
    }

    /// Reads the last frame back: width, height and tightly packed sRGB RGBA8 rows, top row first.
    pub fn read_pixels(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Option<(u32, u32, Vec<u8>)> {
        let t = self.target.as_ref()?;
        let [w, h] = t.size;
        let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read back"),
            size: (row * h) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&Default::default());
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo { texture: &t.colour, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
            wgpu::TexelCopyBufferInfo { buffer: &buffer, layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) } },
            wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        );
        queue.submit([encoder.finish()]);
        let slice = buffer.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        device.poll(wgpu::PollType::wait_indefinitely()).ok()?;
        let data = slice.get_mapped_range().ok()?;
        let mut pixels = Vec::with_capacity((w * h * 4) as usize);
        for y in 0..h as usize {
            pixels.extend_from_slice(&data[y * row as usize..y * row as usize + (w * 4) as usize]);
        }
        drop(data);
        buffer.unmap();
        Some((w, h, pixels))
    }
}

/// How a pipeline meets the depth buffer.
#[derive(Clone, Copy, PartialEq)]
enum Depth {
    /// Tested and written: hidden behind what is nearer.
    Tested,
    /// Drawn over what is there, depth left alone (the force network, inside the spheres it joins).
    Over,
}

/// A pipeline of the viewport: one quad (six vertices) per instance, alpha-blended into the colour
/// target; `shader` is (shader name, vertex entry, fragment entry), `buffers` its per-instance vertex
/// buffers (none when the vertex stage reads storage).
fn impostor_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: (&str, &str, &str),
    buffers: &[Option<wgpu::VertexBufferLayout>],
    depth: Depth,
) -> wgpu::RenderPipeline {
    let (name, vs, fs) = shader;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor { label: Some(name), source: wgpu::ShaderSource::Wgsl(shader_source(name).into()) });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(name),
        layout: Some(layout),
        vertex: wgpu::VertexState { module: &module, entry_point: Some(vs), compilation_options: Default::default(), buffers },
        primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, cull_mode: None, ..Default::default() },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(depth == Depth::Tested),
            depth_compare: Some(if depth == Depth::Tested { wgpu::CompareFunction::Less } else { wgpu::CompareFunction::Always }),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(fs),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOUR_FORMAT,
                blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The pipeline of spheres read from a device buffer, its bind group layout (group 1: the buffer and the
/// colouring) and the colouring's uniform.
struct DevicePipeline {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    colouring: wgpu::Buffer,
}

impl DevicePipeline {
    fn new(device: &wgpu::Device, camera_layout: &wgpu::BindGroupLayout) -> Self {
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("device spheres"),
            entries: &[entry(0, wgpu::BufferBindingType::Storage { read_only: true }), entry(1, wgpu::BufferBindingType::Uniform)],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("device spheres"),
            bind_group_layouts: &[Some(camera_layout), Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = impostor_pipeline(device, &pipeline_layout, ("spheres_device", "vs_sphere_device", "fs_sphere"), &[], Depth::Tested);
        let colouring = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("device colouring"),
            size: std::mem::size_of::<DeviceColouring>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        DevicePipeline { pipeline, layout, colouring }
    }
}

/// A device of its own, without a window (tests, screenshots): any adapter, software ones included (the
/// GPU backend's, with the adapter's limits).
pub fn headless_device() -> Result<(wgpu::Device, wgpu::Queue, wgpu::AdapterInfo), crate::gpu::GpuError> {
    crate::gpu::open_device()
}
