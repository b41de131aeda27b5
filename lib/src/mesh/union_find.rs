//! Disjoint sets over `0..n` (union by smaller index, path halving): the one union-find of
//! the library — mesh components, UV charts, vertex fans, the slice's largest piece.
//! Hand-written: twenty lines, where a crate would add a dependency for one structure.

use super::Mesh;

/// Disjoint sets over `0..n`; the root of a set is its smallest member.
#[derive(Debug, Clone, Default)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        UnionFind { parent: (0..n as u32).collect() }
    }

    /// Back to `n` singletons, reusing the buffer.
    pub fn reset(&mut self, n: usize) {
        self.parent.clear();
        self.parent.extend(0..n as u32);
    }

    /// The root of `x`'s set.
    pub fn find(&mut self, mut x: u32) -> u32 {
        let p = &mut self.parent;
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }

    /// Joins the sets of `a` and `b`; `true` when they were apart.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb) as usize] = ra.min(rb);
        true
    }
}

/// How many separate fans the faces `fan` around vertex `v` form: faces that share a vertex
/// other than `v` (an edge through `v`) are joined. One fan is a manifold vertex; more is a
/// bow-tie. Sorts the faces' other corners (O(k log k) for k faces) rather than comparing
/// every pair, so a vertex shared by 200,000 faces (one long OBJ polygon, fanned) is fast.
/// `sets` and `scratch` are reused buffers.
pub fn fan_count(
    mesh: &Mesh,
    v: u32,
    fan: &[u32],
    sets: &mut UnionFind,
    scratch: &mut Vec<(u32, u32)>,
) -> usize {
    sets.reset(fan.len());
    scratch.clear();
    for (i, &f) in fan.iter().enumerate() {
        for &x in &mesh.faces[f as usize] {
            if x != v {
                scratch.push((x, i as u32));
            }
        }
    }
    scratch.sort_unstable();
    for w in scratch.windows(2) {
        if w[0].0 == w[1].0 {
            sets.union(w[0].1, w[1].1);
        }
    }
    (0..fan.len() as u32).filter(|&i| sets.find(i) == i).count()
}

/// Face components (faces sharing a vertex are connected): a label per face, 0 for the
/// largest (ties: the one whose first face comes first), and the sizes in faces by label.
pub fn face_components(mesh: &Mesh) -> (Vec<u32>, Vec<usize>) {
    let mut sets = UnionFind::new(mesh.positions.len());
    for t in &mesh.faces {
        sets.union(t[0], t[1]);
        sets.union(t[0], t[2]);
    }
    let mut label = vec![u32::MAX; mesh.positions.len()];
    let mut sizes: Vec<usize> = Vec::new();
    let mut face_label = Vec::with_capacity(mesh.faces.len());
    for t in &mesh.faces {
        let r = sets.find(t[0]) as usize;
        if label[r] == u32::MAX {
            label[r] = sizes.len() as u32;
            sizes.push(0);
        }
        sizes[label[r] as usize] += 1;
        face_label.push(label[r]);
    }
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&c| (std::cmp::Reverse(sizes[c]), c));
    let mut rank = vec![0u32; sizes.len()];
    for (i, &c) in order.iter().enumerate() {
        rank[c] = i as u32;
    }
    let sorted: Vec<usize> = order.iter().map(|&c| sizes[c]).collect();
    (face_label.iter().map(|&l| rank[l as usize]).collect(), sorted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_pieces_largest_first() {
        let mut a = crate::shapes::cube_sphere(4);
        let b = crate::shapes::cube_sphere(2);
        let off = a.positions.len() as u32;
        let (fa, fb) = (a.faces.len(), b.faces.len());
        a.positions.extend(b.positions.iter().map(|p| *p + glam::Vec3::X * 3.0));
        a.faces.extend(b.faces.iter().map(|f| f.map(|v| v + off)));
        let (labels, sizes) = face_components(&a);
        assert_eq!(sizes, vec![fa.max(fb), fa.min(fb)]);
        assert!(labels[..fa].iter().all(|&l| l == if fa >= fb { 0 } else { 1 }));
        // A bow-tie: two triangles sharing only vertex 0 form two fans; a third face
        // joining them through an edge makes one.
        let mut m = Mesh::new(
            vec![glam::Vec3::ZERO, glam::Vec3::X, glam::Vec3::Y, -glam::Vec3::X, -glam::Vec3::Y],
            vec![[0, 1, 2], [0, 3, 4]],
        );
        let (mut sets, mut scratch) = (UnionFind::default(), Vec::new());
        assert_eq!(fan_count(&m, 0, &[0, 1], &mut sets, &mut scratch), 2);
        m.faces.push([0, 2, 3]);
        assert_eq!(fan_count(&m, 0, &[0, 1, 2], &mut sets, &mut scratch), 1);
        let mut u = UnionFind::new(5);
        assert!(u.union(3, 1) && u.union(4, 3) && !u.union(1, 4));
        assert_eq!((u.find(4), u.find(0)), (1, 0));
    }
}
