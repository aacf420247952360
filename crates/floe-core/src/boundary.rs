//! Static boundaries as boundary particles (Akinci et al. 2012, [AIAT12]).
//!
//! One layer of boundary particles, at the liquid's spacing, stands for each
//! surface one particle radius *outside* the region the liquid may reach
//! (`Boundary::x`): a lattice of liquid resting on it sees the layer where
//! its next layer would be, so the container's `[min, max]` is the region
//! liquid particles occupy. A boundary particle `b` adds `ρ₀ V_b W` to a
//! liquid particle's density ([AIAT12] eq. (6)).
//!
//! - **Container.** Each face is a whole plane, extended one kernel support
//!   past the box's edges, with the flat-layer volume `V_b = d · A_b`
//!   (`A_b` the area of its lattice cell, `d` the liquid spacing). Seen from
//!   the liquid every wall is then complete up to the corner; a face cut at
//!   the edge pushes liquid in the corner towards the missing part (measured:
//!   the side walls of a 10 × 10 column pulled 19% of its weight onto the
//!   floor). Akinci volumes would be wrong here: the extension behind one
//!   face would shrink the volumes of the other face's particles next to it.
//!   In the density and pressure sums a face's particles act from
//!   [`WALL_OFFSET`] spacings behind the first liquid layer
//!   (`Boundary::pressure_x`), their volume scaled to keep the lattice at
//!   rest density: see there for why.
//! - **Obstacles.** A box surface (shrunk by `r`) with Akinci volumes
//!   `V_b = γ / Σ_k W_bk` ([AIAT12] eq. (4)), which adapt to edges and
//!   corners. `γ` is our calibration: the plain Akinci volume of a flat
//!   layer is about 1.43 d³ where the layer stands in for particles of d³,
//!   which compresses liquid along the surface by ~6% at rest; `γ` makes a
//!   flat face exact ([`flat_layer_calibration`]).
//!
//! Each boundary particle records the body it belongs to, so that the force
//! the liquid exerts on the floor, the walls or an obstacle can be reported.

use crate::kernel::CubicSpline;
use crate::neighbors::{Grid, NeighborLists};
use glam::Vec3;

/// What a boundary body is, for reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// Container floor (the face at `min.y`).
    Floor,
    /// Another face of the container (sides, lid).
    Wall(Side),
    /// Obstacle `k` of the scene, in the scene's order.
    Obstacle(u16),
}

/// A face of the container other than the floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The face at `min.x`.
    XMin,
    /// The face at `max.x`.
    XMax,
    /// The face at `max.y` (sampled only for a closed container).
    Lid,
    /// The face at `min.z`.
    ZMin,
    /// The face at `max.z`.
    ZMax,
}

/// The container's bodies, in the order of `Boundary::bodies`: one per face,
/// axis by axis, min side first.
pub const CONTAINER_BODIES: [BodyKind; 6] = [
    BodyKind::Wall(Side::XMin),
    BodyKind::Wall(Side::XMax),
    BodyKind::Floor,
    BodyKind::Wall(Side::Lid),
    BodyKind::Wall(Side::ZMin),
    BodyKind::Wall(Side::ZMax),
];

/// All boundary particles, static for the whole run.
#[derive(Clone, Debug)]
pub struct Boundary {
    /// Where each particle stands for the wall's surface: one particle
    /// radius outside it (m). The neighbour grid, heat exchange and the
    /// exposure count use these.
    pub x: Vec<Vec3>,
    /// Where each particle acts on the liquid's density and pressure (m):
    /// container faces sit `WALL_OFFSET` spacings from the liquid's first
    /// layer, obstacles at `x`. Never closer to the liquid than `x`.
    pub pressure_x: Vec<Vec3>,
    /// Volume in the density and pressure sums (m³).
    pub volume: Vec<f32>,
    /// Volume in the heat exchange with held walls (m³): that of a layer
    /// of the liquid's lattice at `x`.
    pub thermal_volume: Vec<f32>,
    /// Index into `bodies`.
    pub body: Vec<u16>,
    /// The bodies: the six container faces ([`CONTAINER_BODIES`]), then
    /// the obstacles.
    pub bodies: Vec<BodyKind>,
    /// The obstacle boxes `[min, max]` (m), for the solid's contact stage.
    pub obstacles: Vec<(Vec3, Vec3)>,
    /// The grid of boundary particles, built once.
    pub grid: Grid,
}

/// Distance (in liquid spacings `d`) from the liquid's first lattice layer
/// to a container face's layer of boundary particles, whose volumes are
/// scaled so that the lattice still sees rest density there.
///
/// The density solve's pressure force on a liquid particle is the gradient
/// of the density constraints it takes part in (`κ_i` on its own, `κ_j`
/// on its neighbours'; DFSPH and WCSPH alike). A boundary particle carries
/// no constraint, so next to a wall the push of the liquid behind (`κ_j`)
/// has nothing on the wall's side to answer it, and a layer of boundary
/// particles at one spacing (where the liquid's next layer would be) must
/// be approached until its density gradient is about twice that of the
/// missing liquid: at the default settings the first layer's centres
/// sank from r to 0.87–0.94 r from the walls (r the particle radius) and
/// a 20-layer column ended 1.3 cm (0.67 d) lower, its wall layers
/// sliding outwards. The same density seen from farther away rises more
/// steeply: a flat layer at 1.33 d with its volume scaled to match the
/// lattice's density keeps the first layer at 0.97–1.02 r (measured at 5,
/// 20 and 40 layers). The analytic balance of uniform stiffness (density
/// gradient exactly twice) is at 1.46 d; measured there, the solver's
/// non-uniform stiffness near the wall holds the first layer at
/// 1.05–1.10 r, and at 1.2 d at 0.94–0.96 r.
pub const WALL_OFFSET: f32 = 1.33;

/// A closed or open-top container box: liquid stays inside `[min, max]`.
#[derive(Clone, Copy, Debug)]
pub struct ContainerShape {
    /// The lower corner (m).
    pub min: Vec3,
    /// The upper corner (m).
    pub max: Vec3,
    /// True when the lid (face at `max.y`) is sampled too.
    pub closed_top: bool,
}

impl Boundary {
    /// No boundary particle at all (free space), with the container's
    /// bodies listed and an empty grid over `[grid_min, grid_max]` of cell
    /// size `support`.
    pub fn empty(grid_min: Vec3, grid_max: Vec3, support: f32) -> Self {
        Self {
            x: Vec::new(),
            pressure_x: Vec::new(),
            volume: Vec::new(),
            thermal_volume: Vec::new(),
            body: Vec::new(),
            bodies: CONTAINER_BODIES.to_vec(),
            obstacles: Vec::new(),
            grid: Grid::new(grid_min, grid_max, support),
        }
    }

    /// Sample the container and the box obstacles (`[min, max]` pairs, which
    /// liquid stays out of) at spacing `spacing`; `grid_min`/`grid_max` bound
    /// the neighbour grid. Volumes use the kernel `kernel`.
    pub fn sample(
        container: &ContainerShape,
        obstacles: &[(Vec3, Vec3)],
        spacing: f32,
        kernel: &CubicSpline,
        grid_min: Vec3,
        grid_max: Vec3,
    ) -> Self {
        let r = 0.5 * spacing;
        let mut b = Self::empty(grid_min, grid_max, kernel.support());
        b.obstacles = obstacles.to_vec();
        let lo = container.min - Vec3::splat(r);
        let hi = container.max + Vec3::splat(r);
        // Each container face is a plane that runs one kernel support past
        // the box's edges (under the floor, beyond the side walls): seen
        // from the liquid, every wall is then a whole plane up to the
        // corner. A face cut at the edge would push liquid in the corner
        // towards the missing part; at the floor of a 10 × 10 column the
        // side walls so pulled 19% of its weight down onto the floor.
        let ext = kernel.support();
        let (w_lattice, _) = layer_sums(spacing, spacing, kernel);
        let (w_offset, _) = layer_sums(spacing, WALL_OFFSET * spacing, kernel);
        let scale = w_lattice / w_offset;
        for axis in 0..3 {
            for (side, at) in [(0, lo[axis]), (1, hi[axis])] {
                if axis == 1 && side == 1 && !container.closed_top {
                    continue;
                }
                let body = (2 * axis + side) as u16;
                let mut out = Vec3::ZERO;
                out[axis] = if side == 0 { -1.0 } else { 1.0 };
                let shift = out * ((WALL_OFFSET - 1.0) * spacing);
                sample_plane(
                    axis,
                    at,
                    lo - Vec3::splat(ext),
                    hi + Vec3::splat(ext),
                    spacing,
                    |p, area| {
                        b.x.push(p);
                        b.pressure_x.push(p + shift);
                        b.body.push(body);
                        b.volume.push(area * spacing * scale);
                        b.thermal_volume.push(area * spacing);
                    },
                );
            }
        }
        for (k, &(omin, omax)) in obstacles.iter().enumerate() {
            // Shrink by r, but never past the box's middle (thin plates).
            let mid = 0.5 * (omin + omax);
            let lo = (omin + Vec3::splat(r)).min(mid);
            let hi = (omax - Vec3::splat(r)).max(mid);
            let body = b.bodies.len() as u16;
            b.bodies.push(BodyKind::Obstacle(k as u16));
            sample_box_surface(lo, hi, spacing, |p| {
                b.x.push(p);
                b.pressure_x.push(p);
                b.body.push(body);
            });
        }
        b.grid.rebuild(&b.x);
        // Akinci volumes for the obstacles' particles (the container's
        // planes got theirs above).
        let mut lists = NeighborLists::default();
        lists.build(&b.x, &b.grid, kernel.support(), false);
        let gamma = flat_layer_calibration(spacing, spacing, kernel);
        let container_points = b.volume.len();
        for i in container_points..b.x.len() {
            let sum: f32 = lists
                .of(i)
                .iter()
                .filter(|&&j| j as usize >= container_points)
                .map(|&j| kernel.w((b.x[i] - b.x[j as usize]).length()))
                .sum();
            b.volume.push(gamma / sum);
            b.thermal_volume.push(gamma / sum);
        }
        b
    }

    /// Number of boundary particles.
    pub(crate) fn len(&self) -> usize {
        self.x.len()
    }
}

/// `γ = d · d_b² Σ_k W(x_k)` (dimensionless) over a flat square layer of spacing `d_b`
/// through the origin, `d` the liquid's spacing: the volume scale that makes
/// a flat boundary layer stand in exactly for the layer of liquid lattice
/// particles (volume d³ each) it replaces.
pub fn flat_layer_calibration(spacing: f32, boundary_spacing: f32, kernel: &CubicSpline) -> f32 {
    layer_sums(boundary_spacing, 0.0, kernel).0 * spacing / boundary_spacing
}

/// Density (`Σ d³ W`, dimensionless) and its derivative along the normal
/// (1/m) of a flat square layer of spacing `d`, seen from a point at height
/// `s` (m) above one of its particles.
pub fn layer_sums(d: f32, s: f32, kernel: &CubicSpline) -> (f32, f32) {
    let n = (kernel.support() / d).ceil() as i32 + 1;
    let (mut w, mut g) = (0.0, 0.0);
    for i in -n..=n {
        for j in -n..=n {
            let x = Vec3::new(i as f32 * d, s, j as f32 * d);
            let r = x.length();
            w += kernel.w(r) * d * d * d;
            if r > 0.0 {
                g += kernel.grad(x, r).y * d * d * d;
            }
        }
    }
    (w, g)
}

/// Visit a square lattice of spacing at most `spacing` on the plane
/// `x[axis] = at`, over the box `[lo, hi]` of the other two axes, with the
/// area each point stands for.
fn sample_plane(
    axis: usize,
    at: f32,
    lo: Vec3,
    hi: Vec3,
    spacing: f32,
    mut f: impl FnMut(Vec3, f32),
) {
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let nu = (((hi[u] - lo[u]) / spacing).round() as i64).max(1);
    let nv = (((hi[v] - lo[v]) / spacing).round() as i64).max(1);
    let (su, sv) = ((hi[u] - lo[u]) / nu as f32, (hi[v] - lo[v]) / nv as f32);
    for j in 0..=nv {
        for i in 0..=nu {
            let mut p = Vec3::ZERO;
            p[axis] = at;
            p[u] = lo[u] + i as f32 * su;
            p[v] = lo[v] + j as f32 * sv;
            f(p, su * sv);
        }
    }
}

/// Visit the points of a lattice on the surface of the box `[lo, hi]`, with
/// a spacing of at most `spacing` that fits each edge exactly, each point once.
fn sample_box_surface(lo: Vec3, hi: Vec3, spacing: f32, mut f: impl FnMut(Vec3)) {
    let size = hi - lo;
    let n = [0, 1, 2].map(|a| ((size[a] / spacing).round() as i64).max(1));
    let step = Vec3::new(
        size.x / n[0] as f32,
        size.y / n[1] as f32,
        size.z / n[2] as f32,
    );
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            let shell = k == 0 || k == n[2] || j == 0 || j == n[1];
            // Inside the box only the two x faces are on the surface.
            let stride = if shell { 1 } else { n[0] as usize };
            for i in (0..=n[0]).step_by(stride) {
                f(lo + Vec3::new(i as f32 * step.x, j as f32 * step.y, k as f32 * step.z));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surface_lattice_has_each_point_once() {
        let mut pts = Vec::new();
        sample_box_surface(Vec3::ZERO, Vec3::new(1.0, 0.5, 0.25), 0.05, |p| pts.push(p));
        // (21·11·6) lattice points minus the (19·9·4) interior ones.
        assert_eq!(pts.len(), 21 * 11 * 6 - 19 * 9 * 4);
        let mut keys: Vec<_> = pts
            .iter()
            .map(|p| ((p.x * 1e4) as i64, (p.y * 1e4) as i64, (p.z * 1e4) as i64))
            .collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), pts.len());
    }

    #[test]
    fn liquid_lattice_on_a_wall_is_at_rest_density() {
        // A half-space of lattice liquid one spacing above a wall layer: the
        // first liquid layer must see exactly the density of the interior.
        let d = 0.02_f32;
        let k = CubicSpline::new(2.0 * d);
        let c = ContainerShape {
            min: Vec3::ZERO,
            max: Vec3::ONE,
            closed_top: false,
        };
        let b = Boundary::sample(&c, &[], d, &k, Vec3::splat(-0.1), Vec3::splat(1.1));
        let x = Vec3::new(0.5 + 0.5 * d, 0.5 * d, 0.5 + 0.5 * d);
        let mut rho = 0.0;
        for i in -4..=4 {
            for j in 0..=4 {
                for l in -4..=4 {
                    let y = x + Vec3::new(i as f32, j as f32, l as f32) * d;
                    rho += d * d * d * k.w((x - y).length());
                }
            }
        }
        let mut wall_grad = Vec3::ZERO;
        for (p, v) in b.pressure_x.iter().zip(&b.volume) {
            rho += v * k.w((x - *p).length());
            wall_grad += k.grad(x - *p, (x - *p).length()) * *v;
        }
        assert!((rho - 1.0).abs() < 2e-3, "ρ/ρ₀ = {rho}");
        // The floor's layer acts from WALL_OFFSET spacings below the first
        // liquid layer, and its density rises more steeply than that of
        // the liquid layer it stands in for (WALL_OFFSET's doc).
        let floor = (0..b.len())
            .find(|&i| b.bodies[b.body[i] as usize] == BodyKind::Floor)
            .map(|i| b.pressure_x[i].y)
            .unwrap();
        assert!((x.y - floor - WALL_OFFSET * d).abs() < 1e-5);
        let (_, missing) = layer_sums(d, d, &k);
        let steeper = wall_grad.y.abs() / missing.abs();
        assert!((1.4..1.7).contains(&steeper), "gradient ratio {steeper}");
        let g = flat_layer_calibration(d, d, &k);
        assert!((g - 0.7006).abs() < 2e-3, "γ = {g}");
        // No lid on an open container.
        assert!(b
            .x
            .iter()
            .all(|p| p.y < 1.0 || p.x < 0.0 || p.x > 1.0 || p.z < 0.0 || p.z > 1.0));
    }

    #[test]
    fn liquid_lattice_against_an_obstacle_face_is_at_rest_density() {
        // Obstacles use Akinci volumes scaled by γ: a flat face must be exact.
        let d = 0.02_f32;
        let k = CubicSpline::new(2.0 * d);
        let c = ContainerShape {
            min: Vec3::ZERO,
            max: Vec3::ONE,
            closed_top: true,
        };
        let obstacle = (Vec3::splat(0.3), Vec3::splat(0.7));
        let b = Boundary::sample(&c, &[obstacle], d, &k, Vec3::splat(-0.1), Vec3::splat(1.1));
        assert!(b.bodies.contains(&BodyKind::Obstacle(0)));
        let x = Vec3::new(0.3 - 0.5 * d, 0.5, 0.5);
        let mut rho = 0.0;
        for i in 0..=4 {
            for j in -4..=4 {
                for l in -4..=4 {
                    let y = x - Vec3::new(i as f32, j as f32, l as f32) * d;
                    rho += d * d * d * k.w((x - y).length());
                }
            }
        }
        for (p, v) in b.pressure_x.iter().zip(&b.volume) {
            rho += v * k.w((x - *p).length());
        }
        assert!((rho - 1.0).abs() < 5e-3, "ρ/ρ₀ = {rho}");
    }
}
