//! Surface topology: the watertightness check, closed shells, and outward orientation.

use std::collections::HashMap;

use crate::RawMesh;

/// Whether the surface is watertight: every directed edge `(a, b)` occurs exactly once and its
/// twin `(b, a)` exactly once. This means closed (no boundary edge), edge-manifold (no edge with
/// more than two faces) and consistently oriented.
pub fn is_watertight(mesh: &RawMesh) -> bool {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.faces.len() * 3);
    for f in &mesh.faces {
        for k in 0..3 {
            *directed.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    directed.iter().all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

/// Connected components of the surface (faces joined through shared edges), each as a sorted
/// list of face indices; components are ordered by their first face.
pub fn shells(mesh: &RawMesh) -> Vec<Vec<u32>> {
    let n = mesh.faces.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut first_face_of_edge: HashMap<(u32, u32), u32> = HashMap::with_capacity(n * 3 / 2);
    for (fi, f) in mesh.faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            match first_face_of_edge.get(&key) {
                Some(&other) => {
                    let (ra, rb) = (find(&mut parent, fi as u32), find(&mut parent, other));
                    if ra != rb {
                        let (lo, hi) = (ra.min(rb), ra.max(rb));
                        parent[hi as usize] = lo;
                    }
                }
                None => {
                    first_face_of_edge.insert(key, fi as u32);
                }
            }
        }
    }
    let mut index_of_root: HashMap<u32, usize> = HashMap::new();
    let mut out: Vec<Vec<u32>> = Vec::new();
    for fi in 0..n as u32 {
        let r = find(&mut parent, fi);
        let slot = *index_of_root.entry(r).or_insert_with(|| {
            out.push(Vec::new());
            out.len() - 1
        });
        out[slot].push(fi);
    }
    out
}

/// Flips every shell whose enclosed signed volume is negative (faces pointing inwards), so all
/// normals point outwards. Returns the number of shells flipped.
pub fn orient_outward(mesh: &mut RawMesh) -> usize {
    let mut flipped = 0;
    for shell in shells(mesh) {
        let volume: f64 = shell
            .iter()
            .map(|&f| {
                let [a, b, c] = mesh.triangle(f as usize);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum();
        if volume < 0.0 {
            flipped += 1;
            for &f in &shell {
                mesh.faces[f as usize].swap(1, 2);
            }
        }
    }
    flipped
}
