//! What the viewport shows, built on the CPU from a [`Snapshot`]: the orbit camera, the colour maps, the
//! sphere instances, the contact-force network, the walls' wireframes (carried walls drawn with the
//! magnified container pose), and the ground grid and axes. No GPU work here, so it is tested alone.

use super::render::{CameraUniform, DeviceColouring, LineInstance, SphereInstance};
use crate::geometry::WallShape;
use crate::runner::live::{Snapshot, WallView};
use glam::{DQuat, DVec3, Mat4, Vec3};

/// The viewport's background (linear RGB, as the render target takes it): a dark blue-grey, against
/// which the media's and the network's colour maps keep their contrast.
pub const BACKGROUND: [f64; 4] = [0.03, 0.032, 0.04, 1.0];

/// An orbit camera round a target point, z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    pub target: Vec3,
    /// Azimuth about z [rad].
    pub yaw: f32,
    /// Elevation above the xy plane [rad].
    pub pitch: f32,
    /// Distance from the target [m].
    pub distance: f32,
    /// Vertical field of view [rad].
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        OrbitCamera { target: Vec3::ZERO, yaw: -0.9, pitch: 0.6, distance: 1.0, fov_y: 40f32.to_radians() }
    }
}

impl OrbitCamera {
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + Vec3::new(cp * cy, cp * sy, sp) * self.distance
    }

    pub fn view(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye(), self.target, Vec3::Z)
    }

    pub fn proj(&self, aspect: f32) -> Mat4 {
        Mat4::perspective_rh(self.fov_y, aspect.max(1e-3), self.distance * 0.01, self.distance * 20.0)
    }

    /// Drag with the primary button: orbit (pixels -> radians).
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(-1.55, 1.55);
    }

    /// Drag with the secondary or middle button: move the target in the view plane.
    pub fn pan(&mut self, dx: f32, dy: f32, viewport_height: f32) {
        let view = self.view();
        let right = Vec3::new(view.x_axis.x, view.y_axis.x, view.z_axis.x);
        let up = Vec3::new(view.x_axis.y, view.y_axis.y, view.z_axis.y);
        let per_pixel = 2.0 * self.distance * (0.5 * self.fov_y).tan() / viewport_height.max(1.0);
        self.target += (-right * dx + up * dy) * per_pixel;
    }

    /// Scroll: zoom by a factor per notch.
    pub fn zoom(&mut self, scroll: f32) {
        self.distance = (self.distance * (-scroll * 0.002).exp()).clamp(1e-3, 1e3);
    }

    /// Frames a bounding box.
    pub fn frame(&mut self, min: Vec3, max: Vec3) {
        self.target = 0.5 * (min + max);
        let radius = 0.5 * (max - min).length().max(1e-3);
        self.distance = radius / (0.5 * self.fov_y).tan() * 1.1;
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColourBy {
    Speed,
    ContactForce,
    Height,
}

/// How the viewport draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSettings {
    pub colour_by: ColourBy,
    /// Colour-map range of the chosen quantity (m/s, N or m); `None`: the frame's own range.
    pub range: Option<(f32, f32)>,
    pub show_contacts: bool,
    /// The container's displacement is drawn this many times larger (1: true scale).
    pub magnification: f32,
    pub show_grid: bool,
    /// Accounted mesh surfaces drawn coloured by this field (their triangles' edges), else plain.
    pub surface_map: Option<crate::surface::Intensity>,
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            colour_by: ColourBy::Speed,
            range: None,
            show_contacts: true,
            magnification: 1.0,
            show_grid: true,
            surface_map: Some(crate::surface::Intensity::ImpactEnergy),
        }
    }
}

/// The largest value of field `i` over every accounted mesh surface (the top of the map's colour bar).
pub fn surface_map_top(s: &Snapshot, i: crate::surface::Intensity) -> f32 {
    let k = crate::surface::Intensity::ALL.iter().position(|&x| x == i).unwrap_or(0);
    s.surfaces.iter().flat_map(|v| v.fields[k].iter().copied()).fold(0.0f32, f32::max)
}

/// An accounted mesh surface as the edges of its triangles, each triangle's in the colour of its value
/// of `field` on a 0..`top` scale (so the map shows triangle by triangle).
fn surface_wireframe(wall: &WallView, field: &[f32], top: f32, out: &mut Vec<LineInstance>) {
    let WallShape::Mesh(m) = &wall.shape else { return };
    let to_world = |p: DVec3| (wall.rotation * p + wall.translation).as_vec3();
    let top = top.max(f32::MIN_POSITIVE);
    for (t, &v) in m.triangles.iter().zip(field) {
        let [r, g, b] = colour_map(v / top);
        let [a, bb, c] = t.map(|k| to_world(m.vertices[k as usize]));
        for (p, q) in [(a, bb), (bb, c), (c, a)] {
            out.push(line(p, q, 2.5, wall.on_container, [r, g, b, 1.0]));
        }
    }
}

/// The viridis map ([`crate::io::viridis`], sRGB) as linear RGB: the render target is sRGB, so the
/// shader takes linear values.
pub fn colour_map(t: f32) -> [f32; 3] {
    linear(crate::io::viridis(t))
}

/// sRGB to the linear values the shaders take (the render target is sRGB).
fn linear(c: [f32; 3]) -> [f32; 3] {
    c.map(|c| c.powf(2.2))
}

/// The drawn pose of what the container carries, from its simulated pose: the displacement from rest
/// scaled by `k`. Returns world_from_drawn_carried such that drawn = M * simulated.
pub fn magnified_carried(snapshot: &Snapshot, k: f32) -> Mat4 {
    let Some(wall) = snapshot.walls.iter().find(|w| w.on_container) else {
        return Mat4::IDENTITY;
    };
    if (k - 1.0).abs() < 1e-6 {
        return Mat4::IDENTITY;
    }
    let k = k as f64;
    let rot = wall.rotation;
    let rest = wall.rest_translation;
    let drawn_rot = DQuat::from_scaled_axis(rot.to_scaled_axis() * k);
    let drawn_tr = rest + (wall.translation - rest) * k;
    // drawn = T_drawn * T_sim^-1 * simulated
    let sim = glam::DMat4::from_rotation_translation(rot, wall.translation);
    let drawn = glam::DMat4::from_rotation_translation(drawn_rot, drawn_tr);
    (drawn * sim.inverse()).as_mat4()
}

fn line(a: Vec3, b: Vec3, width: f32, carried: bool, colour: [f32; 4]) -> LineInstance {
    LineInstance { a: a.to_array(), width, b: b.to_array(), carried: if carried { 1.0 } else { 0.0 }, colour }
}

/// Wall wireframe segments in the world frame at the wall's simulated pose. `z_top` bounds open walls.
pub fn wall_wireframe(wall: &WallView, z_top: f64, out: &mut Vec<LineInstance>) {
    let colour = [0.75, 0.75, 0.8, 1.0];
    let carried = wall.on_container;
    let to_world = |p: DVec3| (wall.rotation * p + wall.translation).as_vec3();
    let seg = |a: DVec3, b: DVec3, out: &mut Vec<LineInstance>| out.push(line(to_world(a), to_world(b), 1.5, carried, colour));
    for (a, b) in wall.shape.wireframe(z_top) {
        seg(a, b, out);
    }
}

/// Ground grid under the scene and the world axes at the origin (x red, y green, z blue).
pub fn grid_and_axes(centre: Vec3, z: f32, half: f32, spacing: f32, out: &mut Vec<LineInstance>) {
    let grey = [0.35, 0.35, 0.38, 1.0];
    let n = (half / spacing).ceil() as i32;
    for k in -n..=n {
        let s = k as f32 * spacing;
        out.push(line(Vec3::new(centre.x + s, centre.y - half, z), Vec3::new(centre.x + s, centre.y + half, z), 1.0, false, grey));
        out.push(line(Vec3::new(centre.x - half, centre.y + s, z), Vec3::new(centre.x + half, centre.y + s, z), 1.0, false, grey));
    }
    let len = spacing * 2.0;
    out.push(line(Vec3::ZERO, Vec3::X * len, 3.0, false, [0.9, 0.2, 0.2, 1.0]));
    out.push(line(Vec3::ZERO, Vec3::Y * len, 3.0, false, [0.2, 0.8, 0.2, 1.0]));
    out.push(line(Vec3::ZERO, Vec3::Z * len, 3.0, false, [0.25, 0.4, 1.0, 1.0]));
}

/// Bounds of the media (or of a default box when there are none).
pub fn media_bounds(s: &Snapshot) -> (Vec3, Vec3) {
    if s.positions.is_empty() {
        return (Vec3::splat(-0.3), Vec3::splat(0.3));
    }
    let mut lo = Vec3::splat(f32::MAX);
    let mut hi = Vec3::splat(f32::MIN);
    for (p, r) in s.positions.iter().zip(&s.radii) {
        lo = lo.min(Vec3::from_array(*p) - *r);
        hi = hi.max(Vec3::from_array(*p) + *r);
    }
    for w in &s.walls {
        if let WallShape::Bowl(b) = &w.shape {
            let c = w.translation.as_vec3();
            lo = lo.min(c + Vec3::new(-b.outer_radius as f32, -b.outer_radius as f32, b.floor_z as f32));
            hi = hi.max(c + Vec3::new(b.outer_radius as f32, b.outer_radius as f32, b.floor_z as f32));
        }
    }
    (lo, hi)
}

/// The colour-map range used for a frame: the settings' or the frame's own. Speed and contact load run
/// from 0 to their 98th percentile (a few fast or loaded media would otherwise push the rest to the
/// bottom of the map: a black bed), height from the lowest to the highest centre.
pub fn colour_range(s: &Snapshot, settings: &ViewSettings) -> (f32, f32) {
    if let Some(r) = settings.range {
        return r;
    }
    let (lo, hi) = match settings.colour_by {
        ColourBy::Speed => (0.0, percentile(&s.speeds, 0.98)),
        ColourBy::ContactForce => (0.0, percentile(&s.contact_load, 0.98)),
        ColourBy::Height => s.positions.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| (lo.min(p[2]), hi.max(p[2]))),
    };
    if lo > hi || !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi - lo < 1e-9 {
        (lo, lo + 1e-3)
    } else {
        (lo, hi)
    }
}

/// The value below which a fraction `q` of `values` lies (0 for none).
fn percentile(values: &[f32], q: f32) -> f32 {
    let mut v: Vec<f32> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f32 * q).round() as usize;
    *v.select_nth_unstable_by(k, f32::total_cmp).1
}

/// A colour bar the viewport shows beside what it colours: a name, a unit, the range in that unit and
/// the map (sRGB).
#[derive(Debug, Clone, Copy)]
pub struct ColourBar {
    pub label: &'static str,
    pub unit: &'static str,
    pub lo: f32,
    pub hi: f32,
    pub map: fn(f32) -> [f32; 3],
}

/// The colour bars of a frame: the media's quantity, and the force network's range when it is drawn.
pub fn colour_bars(s: &Snapshot, settings: &ViewSettings) -> Vec<ColourBar> {
    let (lo, hi) = colour_range(s, settings);
    let media = match settings.colour_by {
        ColourBy::Speed => ColourBar { label: "media speed", unit: "m/s", lo, hi, map: crate::io::media_colour },
        ColourBy::ContactForce => ColourBar { label: "media contact load", unit: "N", lo, hi, map: crate::io::media_colour },
        ColourBy::Height => ColourBar { label: "media height", unit: "mm", lo: lo * 1e3, hi: hi * 1e3, map: crate::io::media_colour },
    };
    let mut bars = vec![media];
    if let Some((lo, hi)) = s.network_range().filter(|_| settings.show_contacts) {
        bars.push(ColourBar { label: "contact force", unit: "N", lo, hi, map: crate::io::force_colour });
    }
    bars
}

/// The contact-force network as lines: width (1.5 to 6 px) and colour ([`crate::io::force_colour`]) by
/// force over the range drawn, so the weakest and the strongest drawn contact span the whole scale
/// whatever the bed's load.
pub fn network_lines(s: &Snapshot, out: &mut Vec<LineInstance>) {
    let Some((lo, hi)) = s.network_range() else { return };
    let span = (hi - lo).max(1e-12);
    for c in &s.contacts {
        let t = (c.force - lo) / span;
        let [r, g, b] = linear(crate::io::force_colour(t));
        out.push(line(Vec3::from_array(c.a), Vec3::from_array(c.b), 1.5 + 4.5 * t, true, [r, g, b, 1.0]));
    }
}

/// The support springs as coils, from their attachment on the container to their seat.
pub fn spring_lines(s: &Snapshot, out: &mut Vec<LineInstance>) {
    let colour = [0.9, 0.75, 0.25, 1.0];
    for &[a, b] in &s.springs {
        let coil = crate::runner::live::spring_coil(a, b);
        for w in coil.windows(2) {
            out.push(line(Vec3::from_array(w[0]), Vec3::from_array(w[1]), 2.0, false, colour));
        }
    }
}

/// The colouring of spheres drawn from the device buffer under these settings; `None` where the quantity
/// is not there (colour by contact force needs the CPU's contact loads).
pub fn device_colouring(s: &Snapshot, settings: &ViewSettings) -> Option<DeviceColouring> {
    let quantity = match settings.colour_by {
        ColourBy::Speed => 0.0,
        ColourBy::Height => 1.0,
        ColourBy::ContactForce => return None,
    };
    let (lo, hi) = colour_range(s, settings);
    let table = std::array::from_fn(|k| {
        let [r, g, b] = linear(crate::io::media_colour(k as f32 / 15.0));
        [r, g, b, 1.0]
    });
    Some(DeviceColouring { range: [lo, 1.0 / (hi - lo).max(1e-12), quantity, 0.0], table })
}

/// The instances one frame draws (kept between frames so that their storage is reused).
#[derive(Debug, Default)]
pub struct FrameGeometry {
    pub spheres: Vec<SphereInstance>,
    /// Depth-tested lines: walls, springs, the grid and axes.
    pub lines: Vec<LineInstance>,
    /// Lines drawn over the media: the force network, whose lines run from centre to centre inside the
    /// spheres and would be hidden by them.
    pub overlay: Vec<LineInstance>,
}

/// Everything one frame draws; with `spheres_on_device` the spheres are left to the device buffer (see
/// [`device_colouring`]).
pub fn build_frame(
    s: &Snapshot,
    settings: &ViewSettings,
    camera: &OrbitCamera,
    size: [u32; 2],
    spheres_on_device: bool,
    out: &mut FrameGeometry,
) -> CameraUniform {
    let FrameGeometry { spheres, lines, overlay } = out;
    spheres.clear();
    lines.clear();
    overlay.clear();
    let (lo, hi) = colour_range(s, settings);
    let span = (hi - lo).max(1e-12);
    for k in (0..s.positions.len()).filter(|_| !spheres_on_device) {
        let v = match settings.colour_by {
            ColourBy::Speed => s.speeds[k],
            ColourBy::ContactForce => s.contact_load[k],
            ColourBy::Height => s.positions[k][2],
        };
        let [r, g, b] = linear(crate::io::media_colour((v - lo) / span));
        spheres.push(SphereInstance { centre: s.positions[k], radius: s.radii[k], colour: [r, g, b, 1.0] });
    }
    if settings.show_contacts {
        network_lines(s, overlay);
    }
    spring_lines(s, lines);
    let (mlo, mhi) = media_bounds(s);
    let map = settings.surface_map.map(|i| (crate::surface::Intensity::ALL.iter().position(|&x| x == i).unwrap_or(0), surface_map_top(s, i)));
    for (k, w) in s.walls.iter().enumerate() {
        let field = map.and_then(|(f, top)| s.surfaces.iter().find(|v| v.wall == k && !v.fields[f].is_empty()).map(|v| (&v.fields[f], top)));
        match field {
            Some((values, top)) => surface_wireframe(w, values, top, lines),
            None => wall_wireframe(w, (mhi.z as f64).max(mlo.z as f64 + 0.05), lines),
        }
    }
    if settings.show_grid {
        let half = ((mhi - mlo).max_element() * 0.75).max(0.1);
        let spacing = 0.5 * 10f32.powf(half.log10().floor());
        grid_and_axes(0.5 * (mlo + mhi), mlo.z - 0.02 * half, half, spacing, lines);
    }
    let aspect = size[0] as f32 / size[1].max(1) as f32;
    CameraUniform::new(camera.view(), camera.proj(aspect), magnified_carried(s, settings.magnification), size)
}
