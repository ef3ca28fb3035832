//! Building the GPU engine's parts for one scene: the kernels' specialisation, the grid's box, the
//! pipelines and the buffers with their bind groups (`GpuEngine::with_device` puts them together).

use super::{
    Buffers, GpuError, KernelSpec, MAX_BATCH, MAX_CELLS, MAX_WALLS, NormalPart, Params, Pipelines, STATS, Schedule, WALLS_BYTES, grid_bytes, machine, mesh,
};
use crate::geometry::WallShape;
use crate::machine::Machine;
use crate::scene::{NormalSpec, Scene, TangentialKind};
use crate::world::World;
use glam::DVec3;
use wgpu::util::DeviceExt;

/// What the kernels are specialised for in this scene (src/gpu/shader.rs assembles them).
pub(super) fn kernel_spec(scene: &Scene, world: &World) -> KernelSpec {
    let p = &world.particles;
    let n = p.len();
    // an empty container runs too (its spheres' grid is one cell)
    let r_max = p.radius.iter().cloned().fold(0.0, f64::max);
    let r_min = p.radius.iter().cloned().fold(r_max, f64::min);
    // A cell of one largest diameter holds at most 8 equal spheres that do not overlap (one at each
    // corner); 16 leaves room for overlaps and clustering, times the volume ratio for smaller ones.
    let size_ratio = if n == 0 { 1 } else { (r_max / r_min).powi(3).ceil() as u32 };
    KernelSpec {
        normal: match scene.contact.normal {
            NormalSpec::Linear { .. } => NormalPart::Linear,
            _ => NormalPart::Hertz,
        },
        tangential: scene.contact.tangential == TangentialKind::History,
        // 12 equal spheres can touch one (the kissing number); more for mixed sizes
        history_slots: if n == 0 || r_max / r_min <= 1.25 { 16 } else { 32 },
        cell_crowd: (16 * size_ratio).min(128),
        machine: matches!(world.machine, Machine::Dynamic { .. }),
        mesh: world.walls.iter().any(|w| matches!(w.shape, WallShape::Mesh(_))),
        surfaces: scene.output.surfaces,
    }
}

/// The spheres' grid: its lowest corner [m], the cell's size [m] (one largest diameter) and the cells
/// along each axis.
pub(super) struct GridPlan {
    pub origin: DVec3,
    pub cell: f64,
    pub dims: [u32; 3],
    pub cells: u32,
}

/// The grid over the spheres' box and every bowl's and mesh's, with a margin for what moves.
pub(super) fn plan_grid(world: &World) -> Result<GridPlan, GpuError> {
    let p = &world.particles;
    let n = p.len();
    let cell = if n == 0 { 1.0 } else { 2.0 * p.radius.iter().cloned().fold(0.0, f64::max) };
    let (mut lo, mut hi) = if n == 0 { (DVec3::ZERO, DVec3::ZERO) } else { (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)) };
    for x in &p.pos {
        lo = lo.min(*x);
        hi = hi.max(*x);
    }
    for w in &world.walls {
        let t = w.state.translation;
        match &w.shape {
            WallShape::Bowl(b) => {
                lo = lo.min(t + DVec3::new(-b.outer_radius, -b.outer_radius, b.floor_z));
                hi = hi.max(t + DVec3::new(b.outer_radius, b.outer_radius, b.floor_z));
            }
            WallShape::Mesh(m) if n > 0 => {
                // the mesh's box, turned into the world (its eight corners)
                let (a, b) = m.bounds();
                for k in 0..8 {
                    let c = DVec3::new([a.x, b.x][k & 1], [a.y, b.y][(k >> 1) & 1], [a.z, b.z][k >> 2]);
                    let x = t + w.state.rotation * c;
                    lo = lo.min(x);
                    hi = hi.max(x);
                }
            }
            _ => {}
        }
    }
    // a little room sideways, more upwards (spheres thrown up by the shaking); spheres that leave the
    // box still interact correctly (they are binned into its edge cells, which then hold many)
    let ext = hi - lo;
    let margin = DVec3::new(0.05 * ext.x, 0.05 * ext.y, 0.5 * ext.z) + DVec3::splat(4.0 * cell);
    let (lo, hi) = (lo - margin, hi + margin);
    let dims = ((hi - lo) / cell).ceil().max(DVec3::ONE);
    let cells = dims.x * dims.y * dims.z;
    if cells > MAX_CELLS {
        return Err(GpuError::Unsupported(format!(
            "the GPU grid would need {cells:.3e} cells of {cell:.3e} m over the spheres' box {:?} to {:?} (at most {MAX_CELLS:e}): the spheres are too spread out for it",
            lo.to_array(),
            hi.to_array(),
        )));
    }
    Ok(GridPlan { origin: lo, cell, dims: [dims.x as u32, dims.y as u32, dims.z as u32], cells: cells as u32 })
}

/// The one bind group layout of every kernel (the bindings of shaders/dem.wgsl).
pub(super) fn layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    };
    // binding 0 the parameters; 5 the pair table and 16 the meshes are only read
    let entries: Vec<_> = std::iter::once(entry(0, wgpu::BufferBindingType::Uniform))
        .chain((1..=18).map(|b| entry(b, wgpu::BufferBindingType::Storage { read_only: b == 5 || b == 16 })))
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("dem"), entries: &entries })
}

/// Every kernel of the step for `spec`, from the assembled module.
pub(super) fn pipelines(device: &wgpu::Device, layout: &wgpu::BindGroupLayout, spec: KernelSpec) -> Pipelines {
    let module =
        device.create_shader_module(wgpu::ShaderModuleDescriptor { label: Some("dem"), source: wgpu::ShaderSource::Wgsl(super::assemble(spec).into()) });
    let pipeline_layout =
        device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some("dem"), bind_group_layouts: &[Some(layout)], immediate_size: 0 });
    let pipeline = |entry: &str, mode: Option<f64>| {
        let constants = mode.map(|m| [("MODE", m)]);
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions { constants: constants.as_ref().map_or(&[], |c| &c[..]), ..Default::default() },
            cache: None,
        })
    };
    Pipelines {
        open: pipeline("integrate", Some(0.0)),
        close: pipeline("integrate", Some(1.0)),
        close_open: pipeline("integrate", Some(2.0)),
        bin_count: pipeline("bin_count", None),
        scan_cells: pipeline("scan_cells", None),
        scan_blocks: pipeline("scan_blocks", None),
        bin_place: pipeline("bin_place", None),
        bin_sort: pipeline("bin_sort", None),
        forces: pipeline("forces", None),
        reduce: pipeline("reduce_walls", None),
        sort: [0.0, 1.0, 2.0].map(|part| [pipeline("sort_gather", Some(part)), pipeline("sort_put", Some(part))]),
        rename: spec.tangential.then(|| pipeline("sort_rename", None)),
        machine: spec.machine.then(|| [pipeline("machine_open", None), pipeline("machine_close", Some(0.0)), pipeline("machine_close", Some(1.0))]),
    }
}

/// The sizes the buffers are made for.
pub(super) struct Sizes {
    pub n: usize,
    pub spec: KernelSpec,
    pub cells: u32,
    pub accounts_bytes: usize,
    pub material_count: usize,
}

impl Buffers {
    /// Every buffer of the engine, after checking the largest against what the adapter binds (named).
    pub(super) fn new(device: &wgpu::Device, adapter: &wgpu::AdapterInfo, world: &World, size: &Sizes, params: &Params) -> Result<Buffers, GpuError> {
        let Sizes { n, spec, cells, accounts_bytes, material_count } = *size;
        let half = n * spec.history_slots as usize / 2 * 16;
        let wall_history_bytes = n * world.walls.len().max(1) * spec.wall_slots() as usize * 16;
        let limit = device.limits().max_storage_buffer_binding_size;
        // the largest buffers against what the device binds, named, before any is made
        for (what, bytes) in [
            ("the grid's cells", grid_bytes(cells, n)),
            ("each half of a pair-history buffer", half),
            ("the spheres", n * 64),
            ("the wall-contact history", wall_history_bytes),
            ("the mesh walls", mesh::packed_words(&world.walls) * 4),
            ("the surface accounts", accounts_bytes),
        ] {
            if bytes as u64 > limit {
                return Err(GpuError::Device(format!(
                    "{what} would take {:.0} MiB in one buffer; the adapter {} binds at most {:.0} MiB (max_storage_buffer_binding_size): fewer spheres, or a GPU with a larger limit",
                    bytes as f64 / 1048576.0,
                    adapter.name,
                    limit as f64 / 1048576.0
                )));
            }
        }
        let (mesh_words, mesh_headers) = mesh::pack(&world.walls);
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        let read = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
        // (at least 16 bytes: an empty container's buffers may not be empty)
        let make = |label: &str, size: usize, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size: size.max(16) as u64, usage, mapped_at_creation: false })
        };
        let schedule_bytes = match Schedule::of(world) {
            Schedule::Shaft => 16 * MAX_BATCH as usize,
            Schedule::Walls => WALLS_BYTES as usize * MAX_BATCH as usize,
            Schedule::None => 16,
        };
        let groups = (n as u32).div_ceil(super::WG) as usize;
        let machine_bytes = std::mem::size_of::<machine::MachineGpu>();
        Ok(Buffers {
            params: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("params"),
                contents: bytemuck::bytes_of(params),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            }),
            walls: make("walls", WALLS_BYTES as usize, usage),
            particles: make("particles", n * 64, usage),
            loads: make("loads", n * 32, usage),
            material: make("material", n * 4, usage),
            order: make("order", n * 4, usage),
            pairs: make("pairs", material_count.pow(2) * 32, usage),
            cells: make("cells", grid_bytes(cells, n), usage),
            history: [[make("history 0a", half, usage), make("history 0b", half, usage)], [make("history 1a", half, usage), make("history 1b", half, usage)]],
            wall_history: make("wall history", wall_history_bytes, usage),
            meshes: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("meshes"),
                contents: bytemuck::cast_slice(&mesh_words),
                usage: wgpu::BufferUsages::STORAGE,
            }),
            mesh_headers,
            partials: make("partials", groups * MAX_WALLS * 32, usage),
            stats: make("stats", STATS * 4, usage),
            reaction: make("reaction", MAX_WALLS * 32, usage),
            machine: make("machine", machine_bytes, usage),
            schedule: make("schedule", schedule_bytes, usage),
            read_particles: make("read particles", n * 64, read),
            read_loads: make("read loads", n * 32, read),
            read_order: make("read order", n * 4, read),
            read_stats: make("read stats", STATS * 4, read),
            read_reaction: make("read reaction", MAX_WALLS * 32, read),
            read_machine: make("read machine", machine_bytes, read),
            accounts: make("surface accounts", accounts_bytes, usage),
            read_accounts: make("read surface accounts", accounts_bytes, read),
        })
    }

    /// The two bind groups: history parity 0 reads buffers 0 and writes 1, parity 1 the other way.
    pub(super) fn bind_groups(&self, device: &wgpu::Device, layout: &wgpu::BindGroupLayout) -> [wgpu::BindGroup; 2] {
        let group = |old: &[wgpu::Buffer; 2], new: &[wgpu::Buffer; 2]| {
            let bound = [
                &self.params,
                &self.walls,
                &self.particles,
                &self.loads,
                &self.material,
                &self.pairs,
                &self.cells,
                &old[0],
                &new[0],
                &self.wall_history,
                &self.partials,
                &self.stats,
                &self.reaction,
                &old[1],
                &new[1],
                &self.machine,
                &self.meshes,
                &self.accounts,
                &self.order,
            ];
            let entries: Vec<_> =
                bound.iter().enumerate().map(|(binding, b)| wgpu::BindGroupEntry { binding: binding as u32, resource: b.as_entire_binding() }).collect();
            device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("dem"), layout, entries: &entries })
        };
        let [h0, h1] = &self.history;
        [group(h0, h1), group(h1, h0)]
    }
}
