//! What the dough touches: the table (a plane with friction) and rigid bodies (the tools, the mold, the arm's
//! fingers) as moving signed-distance boundaries. A rigid body is a parry shape at a pose with a velocity; in the cell
//! the shape and pose come from the rapier collider, here they can be given directly.
use nalgebra::Vector3;
use parry3d::math::{Pose, Vector};
use parry3d::shape::SharedShape;

/// A moving rigid body, seen by the dough through its signed distance.
#[derive(Clone)]
pub struct RigidBoundary {
    /// The body's shape, in its own frame.
    pub shape: SharedShape,
    /// World from body.
    pub pose: Pose,
    /// Velocity of the body frame's origin, m/s.
    pub linear_velocity: Vector3<f32>,
    /// Angular velocity about the body frame's origin, rad/s.
    pub angular_velocity: Vector3<f32>,
    /// Coulomb friction with the dough; `None` takes the material's `tool_friction`.
    pub friction: Option<f32>,
    /// For a plate the dough lies on (the mold's halves), the side it lies on, a unit vector in the body's frame:
    /// a node inside whose nearest face looks away from it leaves through this side instead. Without it a plate
    /// no thicker than a cell lets the dough through from above, its nodes being nearer the underside.
    pub top: Option<Vector3<f32>>,
}

impl std::fmt::Debug for RigidBoundary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RigidBoundary")
            .field("shape", &self.shape.shape_type())
            .field("pose", &self.pose)
            .field("linear_velocity", &self.linear_velocity)
            .field("angular_velocity", &self.angular_velocity)
            .field("friction", &self.friction)
            .field("top", &self.top)
            .finish()
    }
}

impl RigidBoundary {
    /// A body at rest.
    pub fn new(shape: SharedShape, pose: Pose) -> Self {
        Self {
            shape,
            pose,
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            friction: None,
            top: None,
        }
    }

    /// An axis-aligned box of the given half extents centred at `centre`, at rest.
    pub fn cuboid(half_extents: Vector3<f32>, centre: Vector3<f32>) -> Self {
        let shape = SharedShape::cuboid(half_extents.x, half_extents.y, half_extents.z);
        Self::new(shape, Pose::from_translation(Vector::new(centre.x, centre.y, centre.z)))
    }

    /// The same body with another shape.
    pub fn with_shape(mut self, shape: SharedShape) -> Self {
        self.shape = shape;
        self
    }

    /// Signed distance from `p` to the surface (negative inside) and the outward unit normal there.
    pub fn signed_distance(&self, p: Vector3<f32>) -> (f32, Vector3<f32>) {
        let q = Vector::new(p.x, p.y, p.z);
        let proj = self.shape.project_point(&self.pose, q, false);
        let d = q - proj.point;
        let len = d.length();
        let n = if len > 1e-12 {
            let n = d / len;
            if proj.is_inside { -n } else { n }
        } else {
            // on the surface: away from the body's origin
            let c = q - self.pose.translation;
            if c.length() > 1e-12 { c.normalize() } else { Vector::Z }
        };
        (if proj.is_inside { -len } else { len }, Vector3::new(n.x, n.y, n.z))
    }

    /// The body's velocity at the world point `p`.
    pub fn velocity_at(&self, p: Vector3<f32>) -> Vector3<f32> {
        let t = self.pose.translation;
        self.linear_velocity + self.angular_velocity.cross(&(p - Vector3::new(t.x, t.y, t.z)))
    }

    /// Moves the body by its velocity for `dt` seconds.
    pub fn advance(&mut self, dt: f32) {
        let v = self.linear_velocity * dt;
        self.pose.translation += Vector::new(v.x, v.y, v.z);
        let w = self.angular_velocity * dt;
        if w.norm() > 0.0 {
            let q = parry3d::math::Rot3::from_scaled_axis(Vector::new(w.x, w.y, w.z));
            self.pose.rotation = (q * self.pose.rotation).normalize();
        }
    }

    /// World bounding box, grown by `margin` on every side: (min, max).
    pub fn bounds(&self, margin: f32) -> (Vector3<f32>, Vector3<f32>) {
        let a = self.shape.compute_aabb(&self.pose);
        let (lo, hi) = (a.mins, a.maxs);
        (Vector3::new(lo.x, lo.y, lo.z).add_scalar(-margin), Vector3::new(hi.x, hi.y, hi.z).add_scalar(margin))
    }
}

/// The table: the plane `z = height`, with Coulomb friction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table {
    /// Height of the top, m.
    pub height: f32,
    /// Coulomb friction; `None` takes the material's `table_friction`.
    pub friction: Option<f32>,
    /// Whether the grid nodes on the table's plane (within half a cell over it) hold as those under it do. Off, the
    /// default for now, the bottom particles sink under the plane where the gather's clamp stops them without F
    /// knowing, and rolled or pressed dough packs (`crates/sim/tests/packing.rs` measures both); on, the particles
    /// fill what det F says. The shipped material, the dumpling's plan and the models were made with it off.
    pub holds_plane: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_distance_normal_and_motion() {
        let mut b = RigidBoundary::cuboid(Vector3::new(0.1, 0.1, 0.05), Vector3::new(0.5, 0.5, 0.5));
        let (d, n) = b.signed_distance(Vector3::new(0.5, 0.5, 0.6));
        assert!((d - 0.05).abs() < 1e-6 && (n - Vector3::z()).norm() < 1e-6);
        let (d, n) = b.signed_distance(Vector3::new(0.5, 0.5, 0.46));
        assert!((d + 0.01).abs() < 1e-6 && (n + Vector3::z()).norm() < 1e-6, "{d} {n}");
        b.linear_velocity = Vector3::new(0.0, 0.0, -1.0);
        b.advance(0.1);
        // now centred at z = 0.4: a point at 0.42 is 3 cm under the top face
        let (d, n) = b.signed_distance(Vector3::new(0.5, 0.5, 0.42));
        assert!((d + 0.03).abs() < 1e-6 && (n - Vector3::z()).norm() < 1e-6, "{d} {n}");
        b.angular_velocity = Vector3::new(0.0, 0.0, 2.0);
        let v = b.velocity_at(Vector3::new(0.6, 0.4, 0.4));
        assert!((v - Vector3::new(0.2, 0.2, -1.0)).norm() < 1e-6, "{v}"); // w x r, r = (0.1, -0.1, 0)
    }
}
