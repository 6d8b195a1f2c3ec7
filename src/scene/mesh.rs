//! Indexed triangle storage: one array per vertex attribute, and per triangle three vertex
//! indices and a material (16 bytes), as glTF stores them.
//!
//! An attribute that every vertex holds at its default value (no vertex colours, no tangents,
//! a second UV set equal to the first) takes no memory at all: its stream stays empty until
//! the first vertex that differs, and is then filled with the default for the vertices before
//! it. So a mesh costs what its data needs, e.g. 12 + 12 + 8 bytes per vertex for positions,
//! normals and UVs.

use glam::{Vec2, Vec3, Vec4};

/// One triangle: three indices into the vertex streams, and an index into
/// [`Scene::materials`](super::Scene::materials).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tri {
    /// Vertex indices, counter-clockwise seen from the front.
    pub v: [u32; 3],
    /// Material index.
    pub material: u32,
}

/// The attributes of one vertex (world space), as importers hand them in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    /// Position.
    pub p: Vec3,
    /// Unit shading normal, or zero for "use the triangle's geometric normal".
    pub n: Vec3,
    /// UV set 0 (TEXCOORD_0; zero when absent).
    pub uv: Vec2,
    /// UV set 1 (TEXCOORD_1); `None` means the same as set 0.
    pub uv1: Option<Vec2>,
    /// Linear RGBA vertex colour (COLOR_0; one when absent).
    pub color: Vec4,
    /// Tangent (xyz unit, w = bitangent sign), or zero when the mesh has none.
    pub tangent: Vec4,
}

impl Default for Vertex {
    fn default() -> Self {
        Vertex { p: Vec3::ZERO, n: Vec3::ZERO, uv: Vec2::ZERO, uv1: None, color: Vec4::ONE, tangent: Vec4::ZERO }
    }
}

/// A vertex attribute stream that stays empty while every vertex holds the default value.
#[derive(Clone, Debug, Default)]
struct Stream<T> {
    data: Vec<T>,
}

impl<T: Copy + PartialEq> Stream<T> {
    /// False if the stream can stay empty for `value`; otherwise fills it to `len` vertices
    /// (with the default) if it was empty, and returns true.
    fn needs(&mut self, value: T, default: T, len: usize) -> bool {
        if self.data.is_empty() {
            if value == default {
                return false;
            }
            self.data.resize(len, default);
        }
        true
    }

    /// Appends the value of vertex `len` (the number of vertices before it).
    fn push(&mut self, value: T, default: T, len: usize) {
        if self.needs(value, default, len) {
            self.data.push(value);
        }
    }

    /// Sets the value of vertex `i` of `len`.
    fn set(&mut self, i: usize, value: T, default: T, len: usize) {
        if self.needs(value, default, len) {
            self.data[i] = value;
        }
    }

    #[inline]
    fn get(&self, i: u32, default: T) -> T {
        self.data.get(i as usize).copied().unwrap_or(default)
    }

    fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<T>()
    }
}

/// Indexed triangles with their vertex attributes, in world space.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    p: Vec<Vec3>,
    n: Stream<Vec3>,
    uv: Stream<Vec2>,
    /// Empty while every vertex's set 1 equals its set 0.
    uv1: Stream<Vec2>,
    color: Stream<Vec4>,
    tangent: Stream<Vec4>,
    tris: Vec<Tri>,
}

impl Mesh {
    /// Number of triangles.
    #[inline]
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// True if there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Number of vertices.
    pub(crate) fn vertex_count(&self) -> usize {
        self.p.len()
    }

    /// Appends a vertex and returns its index, or `None` past `u32::MAX` vertices.
    pub fn push_vertex(&mut self, v: &Vertex) -> Option<u32> {
        let len = self.p.len();
        let index = u32::try_from(len).ok().filter(|&i| i < u32::MAX)?;
        self.p.push(v.p);
        self.n.push(v.n, Vec3::ZERO, len);
        self.uv.push(v.uv, Vec2::ZERO, len);
        match v.uv1 {
            Some(uv1) if uv1 != v.uv && self.uv1.data.is_empty() => {
                // First vertex whose set 1 differs: set 1 of the earlier ones is their set 0.
                self.uv1.data = (0..len as u32).map(|i| self.uv(i)).collect();
                self.uv1.data.push(uv1);
            }
            _ if self.uv1.data.is_empty() => {}
            uv1 => self.uv1.data.push(uv1.unwrap_or(v.uv)),
        }
        self.color.push(v.color, Vec4::ONE, len);
        self.tangent.push(v.tangent, Vec4::ZERO, len);
        Some(index)
    }

    /// Appends a triangle over existing vertices (indices are checked: out-of-range ones
    /// return `false` and add nothing).
    pub fn push_tri(&mut self, v: [u32; 3], material: u32) -> bool {
        if v.iter().any(|&i| i as usize >= self.p.len()) {
            return false;
        }
        self.tris.push(Tri { v, material });
        true
    }

    /// Appends another mesh's vertices and triangles (materials are kept as they are). Returns
    /// `false`, and appends nothing, if the vertices together would pass `u32::MAX`.
    pub fn append(&mut self, other: &Mesh) -> bool {
        if self.p.len() + other.p.len() >= u32::MAX as usize {
            return false;
        }
        let base = self.p.len() as u32;
        for i in 0..other.p.len() as u32 {
            // Cannot fail: the total was checked above.
            let _ = self.push_vertex(&other.vertex(i));
        }
        self.tris.extend(other.tris.iter().map(|t| Tri { v: t.v.map(|i| i + base), material: t.material }));
        true
    }

    /// Puts the triangles in order `order` (a permutation: new triangle `i` is old triangle
    /// `order[i]`), as [`Accel::build`](crate::accel::Accel::build) returns it.
    pub(crate) fn reorder_tris(&mut self, order: &[u32]) {
        debug_assert_eq!(order.len(), self.tris.len());
        self.tris = order.iter().map(|&i| self.tris[i as usize]).collect();
    }

    /// Triangle `i`.
    #[inline]
    pub fn tri(&self, i: u32) -> Tri {
        self.tris[i as usize]
    }

    /// All triangles.
    pub fn tris(&self) -> &[Tri] {
        &self.tris
    }

    /// Material of triangle `i`.
    #[inline]
    pub fn material(&self, i: u32) -> u32 {
        self.tris[i as usize].material
    }

    /// All attributes of vertex `i`.
    pub fn vertex(&self, i: u32) -> Vertex {
        let uv1 = self.uv1.data.get(i as usize).copied();
        Vertex {
            p: self.p[i as usize],
            n: self.normal(i),
            uv: self.uv(i),
            uv1,
            color: self.color(i),
            tangent: self.tangent(i),
        }
    }

    /// Position of vertex `i`.
    #[inline]
    pub fn position(&self, i: u32) -> Vec3 {
        self.p[i as usize]
    }

    /// Shading normal of vertex `i` (zero: use the geometric normal).
    #[inline]
    pub fn normal(&self, i: u32) -> Vec3 {
        self.n.get(i, Vec3::ZERO)
    }

    /// UV set 0 of vertex `i`.
    #[inline]
    pub fn uv(&self, i: u32) -> Vec2 {
        self.uv.get(i, Vec2::ZERO)
    }

    /// UV set `set` (0 or 1) of vertex `i`.
    #[inline]
    pub(crate) fn uv_set(&self, set: u32, i: u32) -> Vec2 {
        if set == 1 {
            if let Some(uv) = self.uv1.data.get(i as usize) {
                return *uv;
            }
        }
        self.uv(i)
    }

    /// Colour of vertex `i`.
    #[inline]
    pub fn color(&self, i: u32) -> Vec4 {
        self.color.get(i, Vec4::ONE)
    }

    /// Tangent of vertex `i` (zero when none).
    #[inline]
    pub(crate) fn tangent(&self, i: u32) -> Vec4 {
        self.tangent.get(i, Vec4::ZERO)
    }

    /// Sets the tangent of vertex `i`.
    pub(crate) fn set_tangent(&mut self, i: u32, t: Vec4) {
        self.tangent.set(i as usize, t, Vec4::ZERO, self.p.len());
    }

    /// Points corner `corner` of triangle `tri` at vertex `v` (which must exist).
    pub(crate) fn set_corner(&mut self, tri: usize, corner: usize, v: u32) {
        debug_assert!((v as usize) < self.p.len());
        self.tris[tri].v[corner] = v;
    }

    /// The three corner positions of triangle `i`.
    #[inline]
    pub fn positions(&self, i: u32) -> [Vec3; 3] {
        self.tris[i as usize].v.map(|k| self.p[k as usize])
    }

    /// Per-triangle corner positions, in triangle order (the input of the BVH build).
    pub fn triangles(&self) -> impl ExactSizeIterator<Item = [Vec3; 3]> + '_ {
        self.tris.iter().map(|t| t.v.map(|k| self.p[k as usize]))
    }

    /// Bytes held: vertex streams and triangle records.
    pub fn memory_bytes(&self) -> usize {
        self.p.len() * 12
            + self.n.bytes()
            + self.uv.bytes()
            + self.uv1.bytes()
            + self.color.bytes()
            + self.tangent.bytes()
            + self.tris.len() * std::mem::size_of::<Tri>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vert(x: f32) -> Vertex {
        Vertex { p: Vec3::new(x, 0.0, 0.0), n: Vec3::Y, uv: Vec2::new(x, 1.0), ..Vertex::default() }
    }

    #[test]
    fn default_streams_take_no_memory_and_read_back_defaults() {
        let mut m = Mesh::default();
        for x in [0.0, 1.0, 2.0] {
            m.push_vertex(&vert(x));
        }
        assert!(m.push_tri([0, 1, 2], 3));
        assert!(!m.push_tri([0, 1, 3], 3), "index 3 is out of range");
        // Positions, normals, UVs and one triangle record: colours, tangents and UV set 1 cost nothing.
        assert_eq!(m.memory_bytes(), 3 * (12 + 12 + 8) + 16);
        assert_eq!(m.color(1), Vec4::ONE);
        assert_eq!(m.tangent(1), Vec4::ZERO);
        assert_eq!(m.uv_set(1, 2), Vec2::new(2.0, 1.0), "set 1 falls back to set 0");
        assert_eq!(m.positions(0), [0.0, 1.0, 2.0].map(|x| Vec3::new(x, 0.0, 0.0)));
        assert_eq!(m.material(0), 3);
    }

    #[test]
    fn a_stream_is_filled_with_defaults_when_a_vertex_first_differs() {
        let mut m = Mesh::default();
        m.push_vertex(&vert(0.0));
        m.push_vertex(&Vertex { color: Vec4::new(0.5, 0.5, 0.5, 1.0), uv1: Some(Vec2::new(7.0, 7.0)), ..vert(1.0) });
        m.push_vertex(&vert(2.0));
        assert_eq!(m.color(0), Vec4::ONE);
        assert_eq!(m.color(1), Vec4::new(0.5, 0.5, 0.5, 1.0));
        assert_eq!(m.color(2), Vec4::ONE);
        assert_eq!(m.uv_set(1, 0), Vec2::new(0.0, 1.0), "earlier vertices keep set 0 as set 1");
        assert_eq!(m.uv_set(1, 1), Vec2::new(7.0, 7.0));
        assert_eq!(m.uv_set(1, 2), Vec2::new(2.0, 1.0), "later vertices without set 1 use set 0");
        m.set_tangent(2, Vec4::new(1.0, 0.0, 0.0, -1.0));
        assert_eq!(m.tangent(0), Vec4::ZERO);
        assert_eq!(m.tangent(2), Vec4::new(1.0, 0.0, 0.0, -1.0));
        // Round trip through `vertex` and `append`.
        let mut copy = Mesh::default();
        copy.push_vertex(&vert(9.0));
        assert!(copy.append(&m));
        for i in 0..3 {
            let (a, b) = (m.vertex(i), copy.vertex(i + 1));
            assert_eq!((a.p, a.n, a.color, a.tangent), (b.p, b.n, b.color, b.tangent));
            assert_eq!(m.uv_set(1, i), copy.uv_set(1, i + 1));
        }
    }
}
