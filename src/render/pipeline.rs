//! The wgpu side of `wavesph render`: two render pipelines of `shaders-wgsl/render.wgsl` (the
//! lit mesh, the instanced particle sprites) into a multisampled `Rgba8UnormSrgb` target
//! with a depth buffer, resolved into the picture's texture, copied to a buffer and read
//! back. Every validation error and timeout is an error, not a panic.

use super::colour::jet;
use super::input::{Frame, Particles};
use super::{frame_camera, point_radius, Options};
use crate::backend::wgpu::{backends, instance, NoAdapter};
use crate::mesh::Mesh;
use anyhow::{anyhow, bail, Context};
use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use wgpu::util::DeviceExt;

const SHADER: &str = include_str!("../../shaders-wgsl/render.wgsl");
const COLOUR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Samples per pixel, resolved into the picture: smooth edges. WebGPU guarantees 4 for both
/// formats on every adapter.
const SAMPLES: u32 = 4;

/// The longest wait for one picture before the render is failed.
const TIMEOUT: Duration = Duration::from_secs(60);

/// The mesh's colour (linear RGB), a water blue, and the share of ambient light.
const SURFACE: [f32; 3] = [0.25, 0.45, 0.8];
const AMBIENT: f32 = 0.2;

/// Towards the fixed light (world space, y up): above, to the left of and in front of the
/// default view, so that the top is brightest, the front lit and the right side in shade.
const LIGHT: Vec3 = Vec3::new(-0.4, 1.0, 0.6);

/// `Uniforms` of render.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Uniforms {
    view: [[f32; 4]; 4],
    projection: [[f32; 4]; 4],
    light: [f32; 4],
    surface: [f32; 4],
    sprite: [f32; 4],
}

/// A mesh vertex of render.wgsl's `mesh_vertex`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MeshVertex {
    position: [f32; 3],
    normal: [f32; 3],
}

/// One instance of render.wgsl's `sprite_vertex`: the centre and the sRGB colour.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Sprite {
    centre: [f32; 3],
    colour: [u8; 4],
}

/// A device with the two pipelines, made once and used for every frame.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    layout: wgpu::BindGroupLayout,
    mesh: wgpu::RenderPipeline,
    sprites: wgpu::RenderPipeline,
    max_size: u32,
    adapter: String,
}

impl Renderer {
    /// Opens the preferred adapter (`WGPU_BACKEND` restricts the APIs tried) and builds the
    /// pipelines; fails with [`NoAdapter`] where there is none.
    pub fn new() -> anyhow::Result<Self> {
        let adapter =
            pollster::block_on(instance().request_adapter(&Default::default())).map_err(|e| {
                NoAdapter {
                    reason: format!("{e} (backends {:?})", backends()),
                }
            })?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({})", info.name, info.backend);
        let limits = wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("wavesph render"),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .with_context(|| format!("opening wgpu device {adapter_name}"))?;
        let (layout, mesh, sprites) = scoped(&device, || {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("render.wgsl"),
                source: wgpu::ShaderSource::Wgsl(SHADER.into()),
            });
            let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("render uniforms"),
                entries: &[wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                }],
            });
            let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("render"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let mesh = pipeline(
                &device,
                &pipeline_layout,
                &module,
                "mesh",
                wgpu::VertexBufferLayout {
                    array_stride: size_of::<MeshVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
                },
            );
            let sprites = pipeline(
                &device,
                &pipeline_layout,
                &module,
                "sprite",
                wgpu::VertexBufferLayout {
                    array_stride: size_of::<Sprite>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
                },
            );
            (layout, mesh, sprites)
        })
        .context("building the render pipelines")?;
        Ok(Self {
            device,
            queue,
            layout,
            mesh,
            sprites,
            max_size: limits.max_texture_dimension_2d,
            adapter: adapter_name,
        })
    }

    /// The adapter, in words.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Draws `frame` as `options` say.
    pub fn render(&self, frame: &Frame, options: &Options) -> anyhow::Result<image::RgbImage> {
        let [width, height] = options.size;
        if !(1..=self.max_size).contains(&width) || !(1..=self.max_size).contains(&height) {
            bail!(
                "a picture of {width}x{height} pixels: this adapter draws 1 to {} each way",
                self.max_size
            );
        }
        let camera = frame_camera(frame, options);
        let uniforms = Uniforms {
            view: camera.view().to_cols_array_2d(),
            projection: camera.projection().to_cols_array_2d(),
            light: LIGHT.normalize().extend(0.0).to_array(),
            surface: [SURFACE[0], SURFACE[1], SURFACE[2], AMBIENT],
            sprite: [point_radius(frame, options), 0.0, 0.0, 0.0],
        };
        let bytes = scoped(&self.device, || self.draw(frame, options, &uniforms))
            .context("drawing the picture")??;
        let row = 4 * width as usize;
        let padded = padded_row(width) as usize;
        let pixels = (0..height as usize)
            .flat_map(|y| bytes[y * padded..y * padded + row].chunks_exact(4))
            .flat_map(|rgba| &rgba[..3])
            .copied()
            .collect();
        image::RgbImage::from_raw(width, height, pixels)
            .ok_or_else(|| anyhow!("the read-back picture has the wrong size"))
    }

    /// Records the pass and the copy back, submits them and returns the padded rows.
    fn draw(
        &self,
        frame: &Frame,
        options: &Options,
        uniforms: &Uniforms,
    ) -> anyhow::Result<Vec<u8>> {
        let [width, height] = options.size;
        let d = &self.device;
        let uniform = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("render uniforms"),
            contents: bytemuck::bytes_of(uniforms),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("render uniforms"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let target = |format, samples, usage| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: Some("render target"),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | usage,
                view_formats: &[],
            })
        };
        let colour = target(COLOUR, 1, wgpu::TextureUsages::COPY_SRC);
        let samples = target(COLOUR, SAMPLES, wgpu::TextureUsages::empty());
        let depth = target(DEPTH, SAMPLES, wgpu::TextureUsages::empty());
        let [colour_view, samples_view, depth_view] =
            [&colour, &samples, &depth].map(|t| t.create_view(&Default::default()));
        let vertex_buffer = |label, contents: &[u8], usage| {
            d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let mesh = frame
            .mesh
            .as_ref()
            .map(mesh_vertices)
            .filter(|(_, indices)| !indices.is_empty())
            .map(|(vertices, indices)| {
                (
                    vertex_buffer(
                        "mesh vertices",
                        bytemuck::cast_slice(&vertices),
                        wgpu::BufferUsages::VERTEX,
                    ),
                    vertex_buffer(
                        "mesh indices",
                        bytemuck::cast_slice(&indices),
                        wgpu::BufferUsages::INDEX,
                    ),
                    indices.len() as u32,
                )
            });
        let sprites = frame
            .particles
            .as_ref()
            .filter(|p| !p.position.is_empty())
            .map(|p| {
                let sprites = sprites(p, options.energy_max);
                (
                    vertex_buffer(
                        "sprites",
                        bytemuck::cast_slice(&sprites),
                        wgpu::BufferUsages::VERTEX,
                    ),
                    sprites.len() as u32,
                )
            });
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render readback"),
            size: padded_row(width) as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = d.create_command_encoder(&Default::default());
        {
            let [r, g, b] = options.background.map(srgb_to_linear);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("render"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &samples_view,
                    depth_slice: None,
                    resolve_target: Some(&colour_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 }),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_bind_group(0, &group, &[]);
            if let Some((vertices, indices, count)) = &mesh {
                pass.set_pipeline(&self.mesh);
                pass.set_vertex_buffer(0, vertices.slice(..));
                pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*count, 0, 0..1);
            }
            if let Some((instances, count)) = &sprites {
                pass.set_pipeline(&self.sprites);
                pass.set_vertex_buffer(0, instances.slice(..));
                pass.draw(0..6, 0..*count);
            }
        }
        encoder.copy_texture_to_buffer(
            colour.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row(width)),
                    rows_per_image: Some(height),
                },
            },
            colour.size(),
        );
        let index = self.queue.submit([encoder.finish()]);
        let mapped = Arc::new(Mutex::new(None));
        let slot = mapped.clone();
        readback.map_async(wgpu::MapMode::Read, .., move |r| {
            *slot.lock().unwrap() = Some(r)
        });
        d.poll(wgpu::PollType::Wait {
            submission_index: Some(index),
            timeout: Some(TIMEOUT),
        })
        .map_err(|e| anyhow!("wgpu: waited {} s for the picture: {e}", TIMEOUT.as_secs()))?;
        match mapped.lock().unwrap().take() {
            Some(Ok(())) => {}
            Some(Err(e)) => bail!("wgpu: mapping the picture: {e}"),
            None => bail!("wgpu: the picture was not mapped after its submission finished"),
        }
        let bytes = readback
            .get_mapped_range(..)
            .map_err(|e| anyhow!("wgpu: reading the picture: {e}"))?
            .to_vec();
        Ok(bytes)
    }
}

/// A pipeline of render.wgsl's `{name}_vertex` and `{name}_fragment`, depth-tested.
fn pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    module: &wgpu::ShaderModule,
    name: &str,
    buffer: wgpu::VertexBufferLayout,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(name),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some(&format!("{name}_vertex")),
            compilation_options: Default::default(),
            buffers: &[Some(buffer)],
        },
        primitive: wgpu::PrimitiveState {
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: wgpu::MultisampleState {
            count: SAMPLES,
            ..Default::default()
        },
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(&format!("{name}_fragment")),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOUR,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// Runs `f` with wgpu's validation and out-of-memory errors caught, returning the first.
fn scoped<T>(device: &wgpu::Device, f: impl FnOnce() -> T) -> anyhow::Result<T> {
    let memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let out = f();
    let errors = [validation, memory].map(|scope| pollster::block_on(scope.pop()));
    match errors.into_iter().flatten().next() {
        Some(e) => bail!("wgpu: {e}"),
        None => Ok(out),
    }
}

/// The vertices and triangle indices drawn of `mesh`: its own with its vertex normals, or,
/// where it has none, three vertices per triangle with the triangle's normal.
fn mesh_vertices(mesh: &Mesh) -> (Vec<MeshVertex>, Vec<u32>) {
    let vertex = |p: Vec3, n: Vec3| MeshVertex {
        position: p.to_array(),
        normal: n.to_array(),
    };
    if mesh.normals.len() == mesh.vertices.len() {
        let vertices = mesh
            .vertices
            .iter()
            .zip(&mesh.normals)
            .map(|(&p, &n)| vertex(p, n));
        return (
            vertices.collect(),
            mesh.triangles.iter().flatten().copied().collect(),
        );
    }
    let vertices: Vec<MeshVertex> = mesh
        .triangles
        .iter()
        .flat_map(|t| {
            let [a, b, c] = t.map(|k| mesh.vertices[k as usize]);
            let n = (b - a).cross(c - a).normalize_or_zero();
            [a, b, c].map(|p| vertex(p, n))
        })
        .collect();
    let indices = (0..vertices.len() as u32).collect();
    (vertices, indices)
}

/// One sprite per particle, in the jet colour of its energy over `energy_max` (by default
/// the largest energy; all blue when that is 0).
fn sprites(particles: &Particles, energy_max: Option<f32>) -> Vec<Sprite> {
    let top = energy_max.unwrap_or_else(|| particles.energy.iter().fold(0.0f32, |m, &e| m.max(e)));
    particles
        .position
        .iter()
        .zip(&particles.energy)
        .map(|(x, &e)| {
            let [r, g, b] = jet(if top > 0.0 { e / top } else { 0.0 });
            Sprite {
                centre: x.to_array(),
                colour: [r, g, b, 255],
            }
        })
        .collect()
}

/// The bytes of one row of the read-back buffer: 4 per pixel, padded to the 256 that a
/// texture-to-buffer copy needs.
fn padded_row(width: u32) -> u32 {
    (4 * width).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
}

/// An sRGB byte as the linear value an sRGB target stores back as that byte.
fn srgb_to_linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_padded_to_256_bytes() {
        assert_eq!(padded_row(1), 256);
        assert_eq!(padded_row(64), 256);
        assert_eq!(padded_row(65), 512);
    }

    #[test]
    fn sprites_run_from_blue_to_red_and_stay_red_above_the_top() {
        let p = Particles {
            position: vec![Vec3::ZERO; 3],
            energy: vec![0.0, 1.0, 4.0],
        };
        let colours = |top| {
            sprites(&p, top)
                .iter()
                .map(|s| s.colour)
                .collect::<Vec<_>>()
        };
        let rgba = |[r, g, b]: [u8; 3]| [r, g, b, 255];
        let (blue, red) = ([0, 0, 127, 255], [127, 0, 0, 255]);
        assert_eq!(colours(None), [blue, rgba(jet(0.25)), red]);
        assert_eq!(colours(Some(1.0)), [blue, red, red]);
    }

    #[test]
    fn the_background_comes_back_as_its_bytes() {
        let encode = |l: f64| {
            if l <= 0.0031308 {
                12.92 * l
            } else {
                1.055 * l.powf(1.0 / 2.4) - 0.055
            }
        };
        for c in [0, 1, 10, 11, 128, 254, 255] {
            let back = 255.0 * encode(srgb_to_linear(c));
            assert!((back - c as f64).abs() < 1e-6, "{c}");
        }
    }
}
