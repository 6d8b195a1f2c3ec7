//! MikkTSpace tangents for normal-mapped meshes that have none.

use super::*;

/// MikkTSpace tangents (Mikkelsen 2008) for the triangles of `mesh` from `start` on, with UV
/// set `set`. MikkTSpace gives a tangent per triangle corner; a vertex whose corners get
/// different tangents is split, so each corner reads its own. Returns `false` if MikkTSpace
/// failed (the tangents are then left at zero).
pub(super) fn generate_tangents(mesh: &mut Mesh, start: usize, set: u32) -> bool {
    let faces = mesh.len() - start;
    let mut g = MikkGeometry { mesh: &*mesh, start, set, corners: vec![[Vec4::ZERO; 3]; faces] };
    if !mikktspace::generate_tangents(&mut g) {
        return false;
    }
    let corners = g.corners;
    // (vertex, tangent bits) → the vertex that carries that tangent.
    let mut carrier: HashMap<(u32, [u32; 4]), u32> = HashMap::new();
    let mut claimed = std::collections::HashSet::new();
    for (k, tri_corners) in corners.iter().enumerate() {
        let tri = start + k;
        for (c, &tg) in tri_corners.iter().enumerate() {
            let v = mesh.tri(tri as u32).v[c];
            let key = (v, tg.to_array().map(f32::to_bits));
            let target = match carrier.get(&key) {
                Some(&w) => w,
                None if claimed.insert(v) => {
                    mesh.set_tangent(v, tg);
                    v
                }
                None => match mesh.push_vertex(&Vertex { tangent: tg, ..mesh.vertex(v) }) {
                    Some(w) => w,
                    None => return false,
                },
            };
            carrier.insert(key, target);
            mesh.set_corner(tri, c, target);
        }
    }
    true
}

/// The triangles of one primitive, seen by MikkTSpace as faces of three vertices. UVs are
/// given as (u, 1 - v), so that the bitangent points up the image, which is glTF's +Y for
/// normal textures. Zero normals (none in the file) are given as the geometric normal.
struct MikkGeometry<'a> {
    mesh: &'a Mesh,
    start: usize,
    set: u32,
    /// The tangents MikkTSpace returns, per triangle corner.
    corners: Vec<[Vec4; 3]>,
}

impl MikkGeometry<'_> {
    fn vertex(&self, face: usize, vert: usize) -> u32 {
        self.mesh.tri((self.start + face) as u32).v[vert]
    }
}

impl mikktspace::Geometry for MikkGeometry<'_> {
    fn num_faces(&self) -> usize {
        self.corners.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.position(self.vertex(face, vert)).to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        let n = self.mesh.normal(self.vertex(face, vert));
        if n != Vec3::ZERO {
            return n.to_array();
        }
        let p = self.mesh.positions((self.start + face) as u32);
        (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero().to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        let uv = self.mesh.uv_set(self.set, self.vertex(face, vert));
        [uv.x, 1.0 - uv.y]
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        self.corners[face][vert] = Vec4::from_array(tangent);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Triangles (0, 2, 1) and (0, 3, 2) over four vertices with normal +Y.
    fn two_triangles(p: [Vec3; 4], uv: [Vec2; 4]) -> Mesh {
        let mut mesh = Mesh::default();
        for k in 0..4 {
            mesh.push_vertex(&Vertex { p: p[k], n: Vec3::Y, uv: uv[k], ..Vertex::default() });
        }
        mesh.push_tri([0, 2, 1], 0);
        mesh.push_tri([0, 3, 2], 0);
        mesh
    }

    #[test]
    fn mikktspace_tangents_follow_the_gltf_convention() {
        // A quad in the XZ plane facing +Y, U along +X and V along +Z (V grows down the image).
        // glTF: T = ∂p/∂u = +X and B = (N × T)·w must point up the image, i.e. to -Z.
        let p =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 0.0, 1.0)];
        let uv = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        let mut mesh = two_triangles(p, uv);
        assert!(generate_tangents(&mut mesh, 0, 0));
        assert_eq!(mesh.vertex_count(), 4, "one smooth UV chart: no vertex is split");
        for i in 0..4 {
            let t = mesh.tangent(i);
            assert!((t.truncate() - Vec3::X).length() < 1e-4, "tangent {t}");
            let b = Vec3::Y.cross(t.truncate()) * t.w;
            assert!((b - Vec3::NEG_Z).length() < 1e-4, "bitangent {b}");
        }
    }

    #[test]
    fn mikktspace_splits_vertices_whose_corners_get_different_tangents() {
        // Two triangles sharing the edge 0–2, the second with its UVs mirrored in U (a mirror
        // seam, as on a symmetric model): T = +X on the first, -X on the second. The two shared
        // vertices must be split so that each triangle reads its own tangent.
        let p =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 0.0)];
        let uv = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0)];
        let mut mesh = two_triangles(p, uv);
        assert!(generate_tangents(&mut mesh, 0, 0));
        assert_eq!(mesh.vertex_count(), 6, "vertices 0 and 2 are split");
        for (tri, want) in [(0u32, Vec3::X), (1, Vec3::NEG_X)] {
            for v in mesh.tri(tri).v {
                let t = mesh.tangent(v);
                assert!((t.truncate() - want).length() < 1e-4, "triangle {tri}: tangent {t}, want {want}");
                assert_eq!(mesh.position(v), p[[0, 1, 2, 3, 0, 2][v as usize]], "a split vertex keeps its position");
            }
        }
    }
}
