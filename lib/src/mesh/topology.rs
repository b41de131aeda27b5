//! Edges, boundary loops, manifoldness and connected components.

use super::Mesh;

/// The undirected edges of a mesh and the faces around each.
///
/// Built by sorting, not hashing: `edges` is sorted by `(min, max)` vertex index, so an
/// edge's index is stable for a given mesh and [`EdgeMap::find`] is a binary search.
#[derive(Debug, Clone)]
pub struct EdgeMap {
    /// Unique edges as `[low, high]` vertex indices, sorted.
    pub edges: Vec<[u32; 2]>,
    /// For every face, the edge index of its sides `(c0,c1)`, `(c1,c2)`, `(c2,c0)`.
    pub face_edges: Vec<[u32; 3]>,
    /// CSR offsets into `edge_face_list`: edge `e`'s faces are `edge_face_list[offsets[e]..offsets[e+1]]`.
    pub offsets: Vec<u32>,
    /// Faces incident to each edge, grouped by edge.
    pub edge_face_list: Vec<u32>,
}

impl EdgeMap {
    /// Builds the edge map of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        let mut half: Vec<(u32, u32, u32)> = Vec::with_capacity(mesh.faces.len() * 3);
        for (f, t) in mesh.faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                half.push((key.0, key.1, (f * 3 + k) as u32));
            }
        }
        half.sort_unstable();
        let mut edges = Vec::with_capacity(half.len() / 2 + 1);
        let mut offsets = Vec::with_capacity(half.len() / 2 + 2);
        let mut edge_face_list = Vec::with_capacity(half.len());
        let mut face_edges = vec![[0u32; 3]; mesh.faces.len()];
        for (i, &(a, b, corner)) in half.iter().enumerate() {
            if i == 0 || (half[i - 1].0, half[i - 1].1) != (a, b) {
                offsets.push(edge_face_list.len() as u32);
                edges.push([a, b]);
            }
            let e = (edges.len() - 1) as u32;
            face_edges[(corner / 3) as usize][(corner % 3) as usize] = e;
            edge_face_list.push(corner / 3);
        }
        offsets.push(edge_face_list.len() as u32);
        EdgeMap { edges, face_edges, offsets, edge_face_list }
    }

    /// Number of unique edges.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// True for a mesh without faces.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// The faces incident to edge `e`.
    pub fn faces_of(&self, e: usize) -> &[u32] {
        &self.edge_face_list[self.offsets[e] as usize..self.offsets[e + 1] as usize]
    }

    /// The index of the edge between `a` and `b`, if it exists.
    pub fn find(&self, a: u32, b: u32) -> Option<usize> {
        self.edges.binary_search(&[a.min(b), a.max(b)]).ok()
    }

    /// True when edge `e` has exactly one face.
    pub fn is_boundary(&self, e: usize) -> bool {
        self.offsets[e + 1] - self.offsets[e] == 1
    }
}

/// A summary of a mesh's connectivity.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    /// Unique undirected edges.
    pub edge_count: usize,
    /// Edges with one face.
    pub boundary_edges: usize,
    /// Edges with three or more faces.
    pub non_manifold_edges: usize,
    /// Vertices whose faces form more than one fan (bow-tie vertices).
    pub non_manifold_vertices: usize,
    /// Edges whose two faces traverse it in the same direction (inconsistent winding).
    pub misoriented_edges: usize,
    /// Closed boundary loops, as vertex cycles (only for manifold boundaries).
    pub boundary_loops: Vec<Vec<u32>>,
    /// Face-connected components: for each face, its component id (0 is the largest).
    pub face_component: Vec<u32>,
    /// Number of components.
    pub component_count: usize,
    /// Vertices referenced by at least one face.
    pub referenced_vertices: usize,
}

impl Topology {
    /// Analyses `mesh`.
    pub fn of(mesh: &Mesh) -> Self {
        let em = EdgeMap::new(mesh);
        Self::with_edges(mesh, &em)
    }

    /// Analyses `mesh` given its edge map.
    pub fn with_edges(mesh: &Mesh, em: &EdgeMap) -> Self {
        let nv = mesh.positions.len();
        let mut boundary_edges = 0;
        let mut non_manifold_edges = 0;
        let mut misoriented_edges = 0;
        let direction = |f: u32, a: u32, b: u32| -> bool {
            let t = mesh.faces[f as usize];
            (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b)
        };
        // Union-find over faces sharing a manifold-or-not edge.
        let mut sets = super::UnionFind::new(mesh.faces.len());
        for e in 0..em.len() {
            let fs = em.faces_of(e);
            match fs.len() {
                1 => boundary_edges += 1,
                2 => {
                    let [a, b] = em.edges[e];
                    if direction(fs[0], a, b) == direction(fs[1], a, b) {
                        misoriented_edges += 1;
                    }
                }
                _ => non_manifold_edges += 1,
            }
            for w in fs.windows(2) {
                sets.union(w[0], w[1]);
            }
        }
        // Components, numbered by decreasing size.
        let roots: Vec<u32> = (0..mesh.faces.len() as u32).map(|f| sets.find(f)).collect();
        let mut size = vec![0u32; mesh.faces.len()];
        for &r in &roots {
            size[r as usize] += 1;
        }
        let mut order: Vec<u32> = (0..mesh.faces.len() as u32).filter(|&r| size[r as usize] > 0).collect();
        order.sort_by_key(|&r| (std::cmp::Reverse(size[r as usize]), r));
        let mut id = vec![0u32; mesh.faces.len()];
        for (i, &r) in order.iter().enumerate() {
            id[r as usize] = i as u32;
        }
        let face_component: Vec<u32> = roots.iter().map(|&r| id[r as usize]).collect();

        // Vertex fans: count faces around each vertex and the fans joined through shared edges.
        let (vf_count, vf) = vertex_faces(mesh);
        let referenced = (0..nv).filter(|&v| vf_count[v + 1] > vf_count[v]).count();
        let mut non_manifold_vertices = 0;
        let (mut local, mut scratch) = (super::UnionFind::default(), Vec::new());
        for v in 0..nv {
            let fan = &vf[vf_count[v] as usize..vf_count[v + 1] as usize];
            if fan.len() < 2 {
                continue;
            }
            // Faces of this fan that share an edge through v are one fan.
            let fans = super::fan_count(mesh, v as u32, fan, &mut local, &mut scratch);
            if fans > 1 {
                non_manifold_vertices += 1;
            }
        }

        Topology {
            edge_count: em.len(),
            boundary_edges,
            non_manifold_edges,
            non_manifold_vertices,
            misoriented_edges,
            boundary_loops: boundary_loops(mesh),
            face_component,
            component_count: order.len(),
            referenced_vertices: referenced,
        }
    }

    /// True when every edge has exactly two faces (no boundary, no non-manifold edge).
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0
    }

    /// True when every edge has one or two faces and every vertex a single fan.
    pub fn is_manifold(&self) -> bool {
        self.non_manifold_edges == 0 && self.non_manifold_vertices == 0
    }

    /// True for a closed, manifold, consistently oriented mesh.
    pub fn is_watertight(&self) -> bool {
        self.is_closed() && self.is_manifold() && self.misoriented_edges == 0
    }

    /// Euler characteristic V − E + F over referenced vertices.
    pub fn euler_characteristic(&self, mesh: &Mesh) -> i64 {
        self.referenced_vertices as i64 - self.edge_count as i64 + mesh.faces.len() as i64
    }
}

/// The key under which positions that are bit-identical (with −0 = +0) are one point.
pub(crate) fn position_key(p: glam::Vec3) -> [u32; 3] {
    p.to_array().map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

/// For every vertex, the first vertex with a bit-identical position: the map that welds
/// corners a writer split (trimesh splits vertices at UV seams, STL stores every corner).
pub fn coincident_vertices(positions: &[glam::Vec3]) -> Vec<u32> {
    let mut first: std::collections::HashMap<[u32; 3], u32> =
        std::collections::HashMap::with_capacity(positions.len());
    positions.iter().enumerate().map(|(i, &p)| *first.entry(position_key(p)).or_insert(i as u32)).collect()
}

/// The mesh's positions with every face renumbered onto the first vertex of its corners'
/// positions ([`coincident_vertices`]): the same faces, in the same order, joined where a
/// writer split them (UV seams, STL, triangle soups), for anything that follows edges —
/// boundaries, components, flat regions. Attributes are not carried.
pub fn welded_topology(mesh: &Mesh) -> Mesh {
    let first = coincident_vertices(&mesh.positions);
    Mesh::new(mesh.positions.clone(), mesh.faces.iter().map(|t| t.map(|v| first[v as usize])).collect())
}

/// The vertex neighbours of a mesh as CSR (offsets, neighbours), from its unique edges.
pub fn vertex_neighbours(mesh: &Mesh) -> (Vec<u32>, Vec<u32>) {
    let em = EdgeMap::new(mesh);
    let mut count = vec![0u32; mesh.vertex_count() + 1];
    for [a, b] in &em.edges {
        count[*a as usize + 1] += 1;
        count[*b as usize + 1] += 1;
    }
    for i in 1..count.len() {
        count[i] += count[i - 1];
    }
    let offsets = count.clone();
    let mut fill = count;
    let mut list = vec![0u32; em.edges.len() * 2];
    for [a, b] in &em.edges {
        list[fill[*a as usize] as usize] = *b;
        fill[*a as usize] += 1;
        list[fill[*b as usize] as usize] = *a;
        fill[*b as usize] += 1;
    }
    (offsets, list)
}

/// CSR offsets of the corners of `faces` by vertex (`nv` vertices, every index below it):
/// vertex `v`'s corners are entries `offsets[v]..offsets[v + 1]`.
fn corner_offsets(faces: &[[u32; 3]], nv: usize) -> Vec<u32> {
    let mut offsets = vec![0u32; nv + 1];
    for t in faces {
        for &v in t {
            offsets[v as usize + 1] += 1;
        }
    }
    for i in 0..nv {
        offsets[i + 1] += offsets[i];
    }
    offsets
}

/// The faces around every vertex in CSR form `(offsets, faces)`: vertex `v`'s faces are
/// `faces[offsets[v]..offsets[v + 1]]`, in increasing face order.
pub fn vertex_faces(mesh: &Mesh) -> (Vec<u32>, Vec<u32>) {
    let nv = mesh.positions.len();
    let offsets = corner_offsets(&mesh.faces, nv);
    let mut fill = offsets.clone();
    let mut faces = vec![0u32; offsets[nv] as usize];
    for (f, t) in mesh.faces.iter().enumerate() {
        for &v in t {
            faces[fill[v as usize] as usize] = f as u32;
            fill[v as usize] += 1;
        }
    }
    (offsets, faces)
}

/// The boundary loops of a mesh, each a cycle of vertex indices in the direction the faces
/// traverse them, longest (most vertices) first. A half-edge `a→b` is on the boundary when
/// no face has `b→a`; found by sorting half-edge keys (no edge map needed, so it is cheap
/// on large scans). Boundary vertices with more than two boundary edges are followed
/// greedily, so loops through bow-tie vertices may be split differently from another
/// tool's choice; counts and lengths still add up.
pub fn boundary_loops(mesh: &Mesh) -> Vec<Vec<u32>> {
    // Outgoing half-edges a→b of every vertex a (CSR), each vertex's list sorted: a
    // half-edge is on the boundary when b's list has no b→a, a binary search. Two counting
    // passes and short sorts (where one sort over all 3F half-edges costs 10 ms at 100K
    // faces); a vertex of degree d costs d log d, not d² (one polygon of a million corners,
    // fanned, has one vertex in every face).
    let nv = mesh.faces.iter().flatten().max().map_or(0, |&m| m as usize + 1);
    let start = corner_offsets(&mesh.faces, nv);
    let mut fill = start[..nv].to_vec();
    let mut out = vec![0u32; start[nv] as usize];
    for t in &mesh.faces {
        for k in 0..3 {
            let a = t[k] as usize;
            out[fill[a] as usize] = t[(k + 1) % 3];
            fill[a] += 1;
        }
    }
    drop(fill);
    for v in 0..nv {
        out[start[v] as usize..start[v + 1] as usize].sort_unstable();
    }
    let outgoing = |v: usize| &out[start[v] as usize..start[v + 1] as usize];
    // The boundary half-edges leaving each vertex, in ascending order of their ends (a
    // repeated half-edge counts once per copy).
    let mut next = Vec::new();
    let mut first = vec![0u32; nv + 1];
    for a in 0..nv {
        let from = next.len();
        first[a] = from as u32;
        for &b in outgoing(a) {
            if b as usize != a && outgoing(b as usize).binary_search(&(a as u32)).is_err() {
                next.push(b);
            }
        }
        // In ascending order already: `outgoing(a)` is sorted.
        debug_assert!(next[from..].is_sorted());
    }
    first[nv] = next.len() as u32;
    // Each vertex's list is used from its end, as a stack.
    let mut end: Vec<u32> = first[1..].to_vec();
    let mut loops = Vec::new();
    for s in 0..nv {
        while end[s] > first[s] {
            let mut lp = vec![s as u32];
            let mut cur = s;
            while end[cur] > first[cur] {
                end[cur] -= 1;
                let to = next[end[cur] as usize];
                if to as usize == s {
                    break;
                }
                lp.push(to);
                cur = to as usize;
            }
            loops.push(lp);
        }
    }
    loops.sort_by_key(|l| std::cmp::Reverse(l.len()));
    loops
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// The loops by the earlier method, kept as an oracle: every half-edge key sorted, each
    /// looked up reversed by binary search, next vertices in a map.
    fn boundary_loops_by_sorting(mesh: &Mesh) -> Vec<Vec<u32>> {
        let key = |a: u32, b: u32| ((a as u64) << 32) | b as u64;
        let mut half: Vec<u64> =
            mesh.faces.iter().flat_map(|t| (0..3).map(move |k| key(t[k], t[(k + 1) % 3]))).collect();
        half.sort_unstable();
        let mut next: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
        for &h in &half {
            let (a, b) = ((h >> 32) as u32, h as u32);
            if a != b && half.binary_search(&key(b, a)).is_err() {
                next.entry(a).or_default().push(b);
            }
        }
        let starts: Vec<u32> = next.keys().copied().collect();
        let mut loops = Vec::new();
        for s in starts {
            while next.get(&s).is_some_and(|v| !v.is_empty()) {
                let mut lp = vec![s];
                let mut cur = s;
                while let Some(to) = next.get_mut(&cur).and_then(|v| v.pop()) {
                    if to == s {
                        break;
                    }
                    lp.push(to);
                    cur = to;
                }
                loops.push(lp);
            }
        }
        loops.sort_by_key(|l| std::cmp::Reverse(l.len()));
        loops
    }

    #[test]
    fn boundary_loops_match_the_sorting_oracle_on_holes_bow_ties_and_repeats() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut checked = 0;
        for n in [1usize, 2, 5, 12, 30] {
            let mut m = grid(n);
            // Holes, repeated and degenerate faces, and a face sharing one vertex only.
            m.faces.retain(|_| rng.random::<f32>() > 0.15);
            if let Some(&f) = m.faces.first() {
                m.faces.push(f);
                m.faces.push([f[0], f[0], f[1]]);
            }
            let k = m.positions.len() as u32;
            m.positions.extend([Vec3::new(-1.0, -1.0, 0.0), Vec3::new(-1.0, -2.0, 0.0)]);
            m.faces.push([0, k, k + 1]);
            let ours = boundary_loops(&m);
            assert_eq!(ours, boundary_loops_by_sorting(&m), "grid {n}");
            checked += ours.len();
        }
        let (scan, _) = crate::shapes::raw_scan(20, 3);
        let loops = boundary_loops(&scan);
        assert!(!loops.is_empty(), "the raw scan is open at the ankle");
        assert_eq!(loops, boundary_loops_by_sorting(&scan));
        assert!(checked > 10, "{checked} loops compared");
        assert!(boundary_loops(&Mesh::new(Vec::new(), Vec::new())).is_empty());
    }

    /// One polygon of 200,000 corners, fanned from its first corner as a reader
    /// triangulates an OBJ `f` line: that corner is in every face. Its one loop is the rim
    /// in order (quadratic in that corner's degree before, minutes; now a blink).
    #[test]
    fn a_fanned_polygon_of_200k_corners_has_its_rim_as_one_loop() {
        let n = 200_000u32;
        let positions = (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                Vec3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let faces = (1..n - 1).map(|i| [0, i, i + 1]).collect();
        let m = Mesh::new(positions, faces);
        let loops = boundary_loops(&m);
        assert_eq!(loops.len(), 1);
        assert!(loops[0].iter().copied().eq(0..n), "the rim, in order");
        let t = Topology::of(&m);
        assert_eq!((t.boundary_edges, t.component_count, t.misoriented_edges), (n as usize, 1, 0));
        assert!(t.is_manifold() && t.boundary_loops == loops);
    }

    /// An open n × n sheet (the shapes module's, flat): one rim of 4n edges.
    fn grid(n: usize) -> Mesh {
        crate::shapes::grid(n, 0.0)
    }

    #[test]
    fn grid_has_one_boundary_loop_of_4n() {
        let m = grid(3);
        let t = Topology::of(&m);
        assert_eq!(t.boundary_loops.len(), 1);
        assert_eq!(t.boundary_loops[0].len(), 12);
        assert_eq!(t.boundary_edges, 12);
        assert!(t.is_manifold());
        assert!(!t.is_closed());
        assert_eq!(t.misoriented_edges, 0);
        assert_eq!(t.component_count, 1);
        assert_eq!(t.euler_characteristic(&m), 1);
    }

    #[test]
    fn bow_tie_and_components_are_found() {
        // Two triangles sharing only vertex 0.
        let m = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y, -Vec3::X, -Vec3::Y], vec![[0, 1, 2], [0, 3, 4]]);
        let t = Topology::of(&m);
        assert_eq!(t.non_manifold_vertices, 1);
        assert_eq!(t.component_count, 2);
        assert_eq!(t.boundary_loops.len(), 2);
    }

    #[test]
    fn flipped_face_is_misoriented_and_fin_is_non_manifold() {
        let mut m = grid(1);
        m.faces[1] = [m.faces[1][0], m.faces[1][2], m.faces[1][1]];
        assert_eq!(Topology::of(&m).misoriented_edges, 1);
        let mut m = grid(1);
        m.positions.push(Vec3::Z);
        m.faces.push([0, 3, 4]); // third face on the diagonal 0-3
        assert_eq!(Topology::of(&m).non_manifold_edges, 1);
    }

    #[test]
    fn edge_map_indexes_faces() {
        let m = grid(2);
        let em = EdgeMap::new(&m);
        assert_eq!(em.len(), 16);
        for (f, t) in m.faces.iter().enumerate() {
            for k in 0..3 {
                let e = em.face_edges[f][k] as usize;
                assert_eq!(Some(e), em.find(t[k], t[(k + 1) % 3]));
                assert!(em.faces_of(e).contains(&(f as u32)));
            }
        }
    }
}
