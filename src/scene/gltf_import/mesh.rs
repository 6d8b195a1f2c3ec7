//! The node hierarchy flattened into world space, and each TRIANGLES primitive's vertices,
//! indices and attributes, counted against the scene caps before they are read.

use super::tangents::generate_tangents;
use super::*;

impl Importer<'_> {
    pub(super) fn node(&mut self, node: gltf::Node, parent: Mat4, mat_ids: &HashMap<Option<usize>, u32>, depth: usize) {
        if depth > 256 {
            self.warn("node hierarchy deeper than 256 levels: the rest is skipped".into());
            return;
        }
        self.scene.node_count += 1;
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if let Some(cam) = node.camera() {
            let eye = world.transform_point3(Vec3::ZERO);
            let fwd = world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z);
            let up0 = world.transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
            let right = fwd.cross(up0).normalize_or(Vec3::X);
            let up = right.cross(fwd);
            let name = cam.name().or(node.name()).unwrap_or_default().to_string();
            let (yfov, ortho) = match cam.projection() {
                gltf::camera::Projection::Perspective(p) => {
                    (if p.yfov().is_finite() && p.yfov() > 0.0 { p.yfov() } else { 0.8 }, None)
                }
                gltf::camera::Projection::Orthographic(o) => {
                    let ok = |v: f32| if v.is_finite() && v != 0.0 { v.abs() } else { 1.0 };
                    (0.8, Some((ok(o.xmag()), ok(o.ymag()))))
                }
            };
            self.scene.cameras.push(Camera { name, eye, forward: fwd, up, right, yfov, ortho });
        }
        if let Some(light) = node.light() {
            use gltf::khr_lights_punctual::Kind;
            let kind = match light.kind() {
                Kind::Point => crate::scene::PunctualKind::Point,
                Kind::Directional => crate::scene::PunctualKind::Directional,
                Kind::Spot { inner_cone_angle, outer_cone_angle } => crate::scene::PunctualKind::Spot {
                    cos_inner: inner_cone_angle.cos(),
                    cos_outer: outer_cone_angle.cos(),
                },
            };
            let intensity = Vec3::from_array(light.color()) * light.intensity();
            if intensity.is_finite() && intensity.max_element() > 0.0 {
                if light.range().is_some() {
                    self.warn("a punctual light's range is ignored (inverse-square falloff everywhere)".into());
                }
                self.scene.lights.push(crate::scene::PunctualLight {
                    kind,
                    position: world.transform_point3(Vec3::ZERO),
                    direction: world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z),
                    intensity,
                });
            }
        }
        if let Some(mesh) = node.mesh() {
            let normal_m = Mat3::from_mat4(world).inverse().transpose();
            let flip = Mat3::from_mat4(world).determinant() < 0.0;
            for prim in mesh.primitives() {
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    self.warn(format!(
                        "mesh {:?}: primitive mode {:?} is not TRIANGLES; skipped",
                        mesh.name().unwrap_or(""),
                        prim.mode()
                    ));
                    continue;
                }
                let mat = mat_ids.get(&prim.material().index()).copied().unwrap_or(0);
                let name = mesh.name().unwrap_or("").to_string();
                // A panic inside the gltf crate's readers skips the primitive instead of crashing.
                let done = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    self.primitive(&prim, world, normal_m, flip, mat, &name)
                }));
                if done.is_err() {
                    self.warn(format!("mesh {name:?}: a primitive could not be read (malformed accessor); skipped"));
                }
            }
        }
        for child in node.children() {
            self.node(child, world, mat_ids, depth + 1);
        }
    }

    pub(super) fn primitive(
        &mut self,
        prim: &gltf::Primitive,
        world: Mat4,
        normal_m: Mat3,
        flip: bool,
        mat: u32,
        mesh_name: &str,
    ) {
        if !self.claim(prim) || !self.accessors_allowed(prim, mesh_name) {
            return;
        }
        let buffers = &self.buffers;
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
        let Some(pos) = reader.read_positions() else {
            self.warn(format!("mesh {mesh_name:?}: a primitive has no positions; skipped"));
            return;
        };
        let pos: Vec<Vec3> = pos.map(|p| world.transform_point3(Vec3::from_array(p))).collect();
        let nv = pos.len();
        let normals: Option<Vec<Vec3>> =
            reader.read_normals().map(|it| it.map(|n| (normal_m * Vec3::from_array(n)).normalize_or_zero()).collect());
        let uvs: Option<Vec<Vec2>> = reader.read_tex_coords(0).map(|it| it.into_f32().map(Vec2::from_array).collect());
        let uvs1: Option<Vec<Vec2>> = reader.read_tex_coords(1).map(|it| it.into_f32().map(Vec2::from_array).collect());
        let colors: Option<Vec<Vec4>> =
            reader.read_colors(0).map(|it| it.into_rgba_f32().map(Vec4::from_array).collect());
        let tangents: Option<Vec<Vec4>> = reader.read_tangents().map(|it| {
            it.map(|t| {
                let v = Mat3::from_mat4(world) * Vec3::new(t[0], t[1], t[2]);
                v.normalize_or_zero().extend(t[3])
            })
            .collect()
        });
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..nv as u32).collect(),
        };
        let sized = |len: Option<usize>| len.is_none_or(|l| l == nv);
        if !sized(normals.as_ref().map(Vec::len))
            || !sized(uvs.as_ref().map(Vec::len))
            || !sized(colors.as_ref().map(Vec::len))
            || !sized(tangents.as_ref().map(Vec::len))
        {
            self.warn(format!(
                "mesh {mesh_name:?}: attribute counts differ from the position count; primitive skipped"
            ));
            return;
        }
        if indices.iter().any(|&i| i as usize >= nv) {
            self.warn(format!("mesh {mesh_name:?}: index out of range ({} vertices); primitive skipped", nv));
            return;
        }
        if !indices.len().is_multiple_of(3) {
            self.warn(format!(
                "mesh {mesh_name:?}: {} indices is not a whole number of triangles; the last {} ignored",
                indices.len(),
                indices.len() % 3
            ));
        }
        // The primitive's vertices, in world space, then its triangles over them.
        let base = self.scene.mesh.vertex_count();
        if base + nv > u32::MAX as usize {
            self.warn(format!("mesh {mesh_name:?}: the scene passes 2^32 vertices; primitive skipped"));
            return;
        }
        for i in 0..nv {
            let v = Vertex {
                p: pos[i],
                n: normals.as_ref().map_or(Vec3::ZERO, |n| n[i]),
                uv: uvs.as_ref().map_or(Vec2::ZERO, |u| u[i]),
                uv1: uvs1.as_ref().map(|u| u[i]),
                color: colors.as_ref().map_or(Vec4::ONE, |c| c[i]),
                tangent: tangents.as_ref().map_or(Vec4::ZERO, |t| t[i]),
            };
            // Within u32 range: checked above.
            let _ = self.scene.mesh.push_vertex(&v);
        }
        let mut bad = 0usize;
        let start = self.scene.mesh.len();
        for t in indices.chunks_exact(3) {
            let mut ids = [t[0] as usize, t[1] as usize, t[2] as usize];
            if flip {
                ids.swap(1, 2);
            }
            let p = ids.map(|i| pos[i]);
            if !p.iter().all(|v| v.is_finite()) {
                bad += 1;
                continue;
            }
            let ng = (p[1] - p[0]).cross(p[2] - p[0]);
            if ng.length_squared() == 0.0 || !ng.is_finite() {
                continue; // degenerate: invisible, skip silently
            }
            self.scene.mesh.push_tri(ids.map(|i| (base + i) as u32), mat);
        }
        if bad > 0 {
            self.warn(format!("mesh {mesh_name:?}: {bad} triangles with NaN or infinite positions skipped"));
        }
        // A normal map without tangents: MikkTSpace tangents, as the glTF spec asks.
        let normal_set = self.scene.materials.get(mat as usize).and_then(|m| m.normal_tex.map(|(t, _)| t.texcoord));
        if let (Some(set), None) = (normal_set, &tangents) {
            if !generate_tangents(&mut self.scene.mesh, start, set) {
                self.warn(format!(
                    "mesh {mesh_name:?}: MikkTSpace could not build tangents; per-triangle ones are used"
                ));
            }
        }
    }

    /// Adds the primitive's triangles and vertices, from its accessors' counts, to what the
    /// scene claims, before any vertex data is read; `false` (with the import's error set)
    /// when the claim passes the caps.
    fn claim(&mut self, prim: &gltf::Primitive) -> bool {
        let claim = match prim.indices() {
            Some(i) => i.count() as u64 / 3,
            None => prim.get(&gltf::Semantic::Positions).map_or(0, |a| a.count() as u64 / 3),
        };
        self.claimed = self.claimed.saturating_add(claim);
        let vertices = prim.get(&gltf::Semantic::Positions).map_or(0, |a| a.count() as u64);
        self.claimed_vertices = self.claimed_vertices.saturating_add(vertices);
        let bytes = self
            .claimed
            .saturating_mul(BYTES_PER_TRIANGLE)
            .saturating_add(self.claimed_vertices.saturating_mul(BYTES_PER_VERTEX));
        // The BVH's own ceiling holds whatever the caps say.
        let ceiling = crate::accel::MAX_TRIANGLES as u64;
        let max_triangles = self.caps.max_triangles.min(ceiling);
        if self.error.is_some() {
            return false;
        }
        if self.claimed > max_triangles {
            self.error = Some(if self.claimed > ceiling && self.caps.max_triangles >= ceiling {
                fmt_err(
                    self.path,
                    format!(
                        "the scene has at least {} triangles, more than the {ceiling} (2^27) relight's BVH can hold",
                        self.claimed
                    ),
                )
            } else {
                Error::Limit {
                    path: self.path.to_path_buf(),
                    msg: format!("the scene has at least {} triangles", self.claimed),
                    limit: max_triangles,
                    flag: "--max-triangles or RELIGHT_MAX_TRIANGLES",
                }
            });
            return false;
        }
        // The growth of the claim goes to the run's memory budget, where textures, the
        // probe and the film are charged too.
        let what = format!(
            "the scene ({} triangles × {BYTES_PER_TRIANGLE} B + {} vertices × {BYTES_PER_VERTEX} B)",
            self.claimed, self.claimed_vertices
        );
        if let Err(e) = self.caps.images.budget.charge(self.path, &what, bytes.saturating_sub(self.charged)) {
            self.error = Some(e);
            return false;
        }
        self.charged = bytes;
        true
    }

    /// Whether the primitive's accessors have component types and shapes the spec allows,
    /// checked before the crate reads them (it reaches `unreachable!()` on others; found by
    /// fuzzing); a warning and `false` otherwise.
    fn accessors_allowed(&mut self, prim: &gltf::Primitive, mesh_name: &str) -> bool {
        use gltf::accessor::{DataType as T, Dimensions as D};
        let ok = |a: Option<gltf::Accessor>, types: &[T], dims: &[D]| {
            a.is_none_or(|a| types.contains(&a.data_type()) && dims.contains(&a.dimensions()))
        };
        let checks = [
            ("indices", ok(prim.indices(), &[T::U8, T::U16, T::U32], &[D::Scalar])),
            ("POSITION", ok(prim.get(&gltf::Semantic::Positions), &[T::F32], &[D::Vec3])),
            ("NORMAL", ok(prim.get(&gltf::Semantic::Normals), &[T::F32], &[D::Vec3])),
            ("TANGENT", ok(prim.get(&gltf::Semantic::Tangents), &[T::F32], &[D::Vec4])),
            ("TEXCOORD_0", ok(prim.get(&gltf::Semantic::TexCoords(0)), &[T::F32, T::U8, T::U16], &[D::Vec2])),
            ("TEXCOORD_1", ok(prim.get(&gltf::Semantic::TexCoords(1)), &[T::F32, T::U8, T::U16], &[D::Vec2])),
            ("COLOR_0", ok(prim.get(&gltf::Semantic::Colors(0)), &[T::F32, T::U8, T::U16], &[D::Vec3, D::Vec4])),
        ];
        if let Some((name, _)) = checks.iter().find(|c| !c.1) {
            self.warn(format!("mesh {mesh_name:?}: the {name} accessor has a component type or shape glTF does not allow; primitive skipped"));
            return false;
        }
        let used = prim.attributes().map(|(_, a)| a).chain(prim.indices());
        if let Some(a) = used.into_iter().find(|a| !accessor_in_range(a, &self.buffers)) {
            self.warn(format!(
                "mesh {mesh_name:?}: accessor {} does not fit its bufferView (count, offset or stride); primitive skipped",
                a.index()
            ));
            return false;
        }
        true
    }
}

/// True if accessor `a`'s elements lie inside its bufferView and the view inside its buffer,
/// with every sum and product checked: the `gltf` crate's reader computes
/// `offset + stride · (count − 1) + size` unchecked (found by fuzzing: a count of 0
/// underflowed), and a stride shorter than an element is not allowed. Sparse accessors are
/// left to the reader.
fn accessor_in_range(a: &gltf::Accessor, buffers: &[Vec<u8>]) -> bool {
    if a.sparse().is_some() {
        return true;
    }
    let Some(view) = a.view() else { return a.count() > 0 };
    let size = a.size();
    let stride = view.stride().unwrap_or(size);
    let end = (a.count().checked_sub(1))
        .and_then(|n| n.checked_mul(stride))
        .and_then(|n| n.checked_add(a.offset()))
        .and_then(|n| n.checked_add(size));
    let view_end = view.offset().checked_add(view.length());
    let buffer_len = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    matches!((end, view_end), (Some(e), Some(v)) if stride >= size && e <= view.length() && v <= buffer_len)
}
