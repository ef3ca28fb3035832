//! The GPU step's WGSL, assembled for one contact law: `shaders/dem.wgsl` with the law's parts, so that an
//! `Off` part is no code in the kernel (as the CPU engine's `Off` types are no code in its loop).

/// The normal part of the law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormalPart {
    Hertz,
    Linear,
}

/// What one kernel is specialised for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KernelSpec {
    pub normal: NormalPart,
    /// Mindlin history (true) or no tangential force (false).
    pub tangential: bool,
    /// History slots per sphere.
    pub history_slots: u32,
    /// The most spheres a grid cell may hold before the step reports it (a crowded cell's sort and
    /// pair loops grow with the square of its count).
    pub cell_crowd: u32,
    /// The dynamic container's kernels (shaders/dem_machine.wgsl): only in a scene that has one.
    pub machine: bool,
    /// Mesh walls (shaders/dem_mesh.wgsl), and so several contacts a sphere and wall.
    pub mesh: bool,
    /// Surface accounting (shaders/dem_surfaces.wgsl): what the media do to every wall and triangle.
    pub surfaces: bool,
}

impl KernelSpec {
    /// Contacts (and history slots) a sphere may have with one wall: the CPU engine's cap on a mesh, one
    /// on an analytic wall.
    pub fn wall_slots(&self) -> u32 {
        if self.mesh { crate::geometry::MAX_CONTACTS_PER_WALL as u32 } else { 1 }
    }
}

const MAIN: &str = include_str!("../../shaders/dem.wgsl");
const HERTZ: &str = include_str!("../../shaders/dem_normal_hertz.wgsl");
const LINEAR: &str = include_str!("../../shaders/dem_normal_linear.wgsl");
const HISTORY: &str = include_str!("../../shaders/dem_tangential_history.wgsl");
const MACHINE: &str = include_str!("../../shaders/dem_machine.wgsl");
const MESH: &str = include_str!("../../shaders/dem_mesh.wgsl");
const SURFACES: &str = include_str!("../../shaders/dem_surfaces.wgsl");

/// The WGSL of the step for `spec`: constants, the main file with its `//#if tangential`, `//#if mesh`
/// and `//#if surfaces` blocks (which may nest) kept or dropped, and the parts.
pub fn assemble(spec: KernelSpec) -> String {
    let mut out =
        format!("const K: u32 = {}u;\nconst CROWD: u32 = {}u;\nconst WALL_SLOTS: u32 = {}u;\n", spec.history_slots, spec.cell_crowd, spec.wall_slots());
    // the open blocks' flags: a line is kept when every one is on
    let mut open: Vec<bool> = Vec::new();
    for line in MAIN.lines().chain(SURFACES.lines().filter(|_| spec.surfaces)) {
        let keep = open.iter().all(|&b| b);
        match line.trim() {
            "//#if tangential" => open.push(spec.tangential),
            "//#if mesh" => open.push(spec.mesh),
            "//#if surfaces" => open.push(spec.surfaces),
            "//#endif" => {
                open.pop();
            }
            _ if keep => {
                out.push_str(line);
                out.push('\n');
            }
            _ => {}
        }
    }
    out.push_str(match spec.normal {
        NormalPart::Hertz => HERTZ,
        NormalPart::Linear => LINEAR,
    });
    if spec.tangential {
        out.push_str(HISTORY);
    }
    if spec.machine {
        out.push_str(MACHINE);
    }
    if spec.mesh {
        out.push_str(MESH);
    }
    out
}

/// Every combination the GPU backend builds (for the shader validation test).
pub fn every_spec() -> Vec<KernelSpec> {
    let mut v = Vec::new();
    for normal in [NormalPart::Hertz, NormalPart::Linear] {
        for tangential in [false, true] {
            for (machine, mesh) in [(false, false), (true, false), (false, true), (true, true)] {
                v.push(KernelSpec { normal, tangential, history_slots: 16, cell_crowd: 16, machine, mesh, surfaces: false });
            }
            if tangential {
                // accounting runs with the history law only (its wall histories give the impacts' onsets)
                for mesh in [false, true] {
                    v.push(KernelSpec { normal, tangential, history_slots: 16, cell_crowd: 16, machine: true, mesh, surfaces: true });
                }
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The frictionless kernel has no history code: the Off part is no code.
    #[test]
    fn a_frictionless_kernel_has_no_history() {
        let spec = KernelSpec { normal: NormalPart::Hertz, tangential: false, history_slots: 16, cell_crowd: 16, machine: false, mesh: false, surfaces: false };
        let text = assemble(spec);
        assert!(!text.contains("hist_new[") && !text.contains("tangential_force") && !text.contains("wall_hist["));
        let with = assemble(KernelSpec { tangential: true, ..spec });
        assert!(with.contains("hist_new[") && with.contains("fn tangential_force"));
    }

    /// A fixed or prescribed bowl's kernel has no container code; a dynamic one's has.
    #[test]
    fn only_a_dynamic_container_brings_its_kernels() {
        let spec = KernelSpec { normal: NormalPart::Hertz, tangential: true, history_slots: 16, cell_crowd: 16, machine: false, mesh: false, surfaces: false };
        assert!(!assemble(spec).contains("fn machine_open"));
        assert!(assemble(KernelSpec { machine: true, ..spec }).contains("fn machine_open"));
        assert!(!assemble(spec).contains("mesh_contacts"));
        assert!(assemble(KernelSpec { mesh: true, ..spec }).contains("fn mesh_contacts"));
    }
}
