//! Boundary meshes of bounded 3-D H-polytopes, for viewers (run.mcap's triangle lists): each
//! face's polygon from the polytope's vertices, ordered counter-clockwise seen from outside,
//! and a fan of triangles over it. Meant for the small polytopes of regions and obstacles
//! (vertex enumeration is O(m³) in the number of faces m).

use super::{HPolytope, Point};

impl HPolytope<3> {
    /// The polygon of each face that has an area (at least three vertices on its plane), its
    /// vertices counter-clockwise seen from outside (along +aₖ). Empty for an empty or
    /// unbounded polytope; redundant faces (that touch in an edge or a point) give nothing.
    pub fn face_polygons(&self) -> Vec<Vec<Point<3>>> {
        let p = self.normalized();
        let verts = p.vertices();
        if verts.len() < 4 {
            return Vec::new();
        }
        let scale = p.b.iter().fold(1.0f64, |s, b| s.max(b.abs()));
        let tol = 1e-7 * scale;
        let mut out = Vec::new();
        for (a, &b) in p.a.iter().zip(&p.b) {
            let mut on: Vec<Point<3>> = verts.iter().filter(|v| (a.dot(v) - b).abs() <= tol).copied().collect();
            if on.len() < 3 {
                continue;
            }
            let c = on.iter().sum::<Point<3>>() / on.len() as f64;
            // An orthonormal frame (u, w) of the face plane with u × w = a (outward normal):
            // counter-clockwise in (u, w) is counter-clockwise seen from outside.
            let n = a.normalize();
            let helper = if n.x.abs() < 0.9 { Point::<3>::x() } else { Point::<3>::y() };
            let u = n.cross(&helper).normalize();
            let w = n.cross(&u);
            on.sort_by(|p, q| {
                let (dp, dq) = (p - c, q - c);
                dp.dot(&w).atan2(dp.dot(&u)).total_cmp(&dq.dot(&w).atan2(dq.dot(&u)))
            });
            out.push(on);
        }
        out
    }

    /// The boundary as triangles (three points each, counter-clockwise seen from outside): a
    /// fan over each face polygon.
    pub fn boundary_triangles(&self) -> Vec<[Point<3>; 3]> {
        let mut out = Vec::new();
        for face in self.face_polygons() {
            for k in 1..face.len() - 1 {
                out.push([face[0], face[k], face[k + 1]]);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(t: &[Point<3>; 3]) -> Point<3> {
        (t[1] - t[0]).cross(&(t[2] - t[0])) / 2.0
    }

    #[test]
    fn a_box_has_six_square_faces_and_twelve_outward_triangles_of_its_area() {
        let b = HPolytope::from_box(&Point::<3>::new(0.0, 0.0, 0.0), &Point::<3>::new(1.0, 2.0, 3.0));
        let faces = b.face_polygons();
        assert_eq!(faces.len(), 6);
        assert!(faces.iter().all(|f| f.len() == 4));
        let tris = b.boundary_triangles();
        assert_eq!(tris.len(), 12);
        let centre = Point::<3>::new(0.5, 1.0, 1.5);
        let mut total = 0.0;
        for t in &tris {
            let n = area(t);
            // Outward: the normal points away from the centre.
            assert!(n.dot(&(t[0] - centre)) > 0.0, "{t:?}");
            total += n.norm();
        }
        assert!((total - 2.0 * (2.0 + 3.0 + 6.0)).abs() < 1e-9, "{total}");
    }

    #[test]
    fn a_redundant_face_and_an_empty_polytope_give_nothing() {
        let mut b = HPolytope::from_box(&Point::<3>::zeros(), &Point::<3>::new(1.0, 1.0, 1.0));
        // Touches the box only at the corner (1, 1, 1).
        b.push(Point::<3>::new(1.0, 1.0, 1.0), 3.0);
        assert_eq!(b.face_polygons().len(), 6);
        b.push(Point::<3>::new(1.0, 0.0, 0.0), -1.0);
        assert!(b.face_polygons().is_empty());
    }

    #[test]
    fn a_cut_corner_adds_a_triangle_face() {
        let mut b = HPolytope::from_box(&Point::<3>::zeros(), &Point::<3>::new(1.0, 1.0, 1.0));
        b.push(Point::<3>::new(1.0, 1.0, 1.0), 2.5);
        let faces = b.face_polygons();
        assert_eq!(faces.len(), 7);
        assert_eq!(faces.iter().filter(|f| f.len() == 3).count(), 1);
        assert_eq!(faces.iter().filter(|f| f.len() == 5).count(), 3);
    }
}
