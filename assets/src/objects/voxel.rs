//! Binary voxel grids and the morphology EGAD applies before meshing: hole filling,
//! opening, largest connected component. Neighbourhoods are 6-connected (face neighbours).

/// A dense boolean grid, x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelGrid {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// One flag per cell, x fastest.
    pub filled: Vec<bool>,
}

const NEIGHBOURS: [[isize; 3]; 6] = [
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
];

impl VoxelGrid {
    /// `value > threshold` per cell of a field laid out like the grid.
    pub fn threshold(dims: [usize; 3], field: &[f64], threshold: f64) -> Self {
        Self {
            dims,
            filled: field.iter().map(|&v| v > threshold).collect(),
        }
    }

    /// Flat index of cell `[i, j, k]` in `filled`.
    pub fn index(&self, [i, j, k]: [usize; 3]) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    fn coords(&self, idx: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [idx % nx, (idx / nx) % ny, idx / (nx * ny)]
    }

    fn neighbours(&self, idx: usize) -> impl Iterator<Item = usize> + '_ {
        let c = self.coords(idx);
        NEIGHBOURS.iter().filter_map(move |d| {
            let mut n = [0usize; 3];
            for a in 0..3 {
                let v = c[a] as isize + d[a];
                if v < 0 || v >= self.dims[a] as isize {
                    return None;
                }
                n[a] = v as usize;
            }
            Some(self.index(n))
        })
    }

    fn on_border(&self, idx: usize) -> bool {
        let c = self.coords(idx);
        (0..3).any(|a| c[a] == 0 || c[a] + 1 == self.dims[a])
    }

    /// Fraction of the grid's border cells that are filled.
    pub fn border_fill_fraction(&self) -> f64 {
        let (mut border, mut filled) = (0usize, 0usize);
        for i in 0..self.filled.len() {
            if self.on_border(i) {
                border += 1;
                filled += self.filled[i] as usize;
            }
        }
        filled as f64 / border.max(1) as f64
    }

    /// Number of filled cells.
    pub fn count(&self) -> usize {
        self.filled.iter().filter(|&&f| f).count()
    }

    /// Fills every empty cell that cannot reach the grid border through empty cells.
    pub fn fill_holes(&mut self) {
        let mut outside = vec![false; self.filled.len()];
        let mut stack: Vec<usize> = (0..self.filled.len())
            .filter(|&i| !self.filled[i] && self.on_border(i))
            .collect();
        for &i in &stack {
            outside[i] = true;
        }
        while let Some(i) = stack.pop() {
            for n in self.neighbours(i) {
                if !self.filled[n] && !outside[n] {
                    outside[n] = true;
                    stack.push(n);
                }
            }
        }
        for (f, o) in self.filled.iter_mut().zip(&outside) {
            *f = !o;
        }
    }

    /// Keeps a cell only if it and all its in-grid face neighbours are filled.
    pub fn erode(&mut self) {
        let next = (0..self.filled.len())
            .map(|i| self.filled[i] && self.neighbours(i).all(|n| self.filled[n]))
            .collect();
        self.filled = next;
    }

    /// Fills a cell if it or any face neighbour is filled.
    pub fn dilate(&mut self) {
        let next = (0..self.filled.len())
            .map(|i| self.filled[i] || self.neighbours(i).any(|n| self.filled[n]))
            .collect();
        self.filled = next;
    }

    /// Morphological opening (erode, then dilate): removes thin spurs and bridges.
    pub fn open(&mut self) {
        self.erode();
        self.dilate();
    }

    /// Keeps only the largest 6-connected component of filled cells.
    pub fn keep_largest_component(&mut self) {
        let mut label = vec![u32::MAX; self.filled.len()];
        let mut best = (0usize, u32::MAX);
        let mut next_label = 0u32;
        for start in 0..self.filled.len() {
            if !self.filled[start] || label[start] != u32::MAX {
                continue;
            }
            let mut size = 0;
            let mut stack = vec![start];
            label[start] = next_label;
            while let Some(i) = stack.pop() {
                size += 1;
                for n in self.neighbours(i) {
                    if self.filled[n] && label[n] == u32::MAX {
                        label[n] = next_label;
                        stack.push(n);
                    }
                }
            }
            if size > best.0 {
                best = (size, next_label);
            }
            next_label += 1;
        }
        for (f, l) in self.filled.iter_mut().zip(&label) {
            *f = *f && *l == best.1;
        }
    }

    /// The grid with `pad` empty cells added on every side.
    pub fn padded(&self, pad: usize) -> VoxelGrid {
        let dims = self.dims.map(|d| d + 2 * pad);
        let mut out = VoxelGrid {
            dims,
            filled: vec![false; dims[0] * dims[1] * dims[2]],
        };
        for idx in 0..self.filled.len() {
            if self.filled[idx] {
                let c = self.coords(idx).map(|v| v + pad);
                let o = out.index(c);
                out.filled[o] = true;
            }
        }
        out
    }

    /// A smooth field in [0, 1]: the occupancy blurred with a separable [1, 2, 1]/4 kernel
    /// along each axis (cells outside the grid count as empty).
    pub fn blurred(&self) -> Vec<f64> {
        let mut field: Vec<f64> = self.filled.iter().map(|&f| f as u8 as f64).collect();
        let strides = [1, self.dims[0], self.dims[0] * self.dims[1]];
        for axis in 0..3 {
            let prev = field.clone();
            for (idx, out) in field.iter_mut().enumerate() {
                let c = self.coords(idx)[axis];
                let lo = if c > 0 {
                    prev[idx - strides[axis]]
                } else {
                    0.0
                };
                let hi = if c + 1 < self.dims[axis] {
                    prev[idx + strides[axis]]
                } else {
                    0.0
                };
                *out = 0.25 * lo + 0.5 * prev[idx] + 0.25 * hi;
            }
        }
        field
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_from(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> bool) -> VoxelGrid {
        let mut filled = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    filled.push(f(i, j, k));
                }
            }
        }
        VoxelGrid { dims, filled }
    }

    #[test]
    fn fill_holes_closes_an_internal_cavity() {
        // A 5³ hollow cube shell inside a 7³ grid: filling it gives the solid cube.
        let shell = |i: usize, j: usize, k: usize| {
            let inside = |v: usize| (1..=5).contains(&v);
            let edge = |v: usize| v == 1 || v == 5;
            inside(i) && inside(j) && inside(k) && (edge(i) || edge(j) || edge(k))
        };
        let mut g = grid_from([7, 7, 7], shell);
        assert_eq!(g.count(), 125 - 27);
        g.fill_holes();
        assert_eq!(g.count(), 125);
    }

    #[test]
    fn opening_removes_a_thin_spur_and_largest_component_drops_islands() {
        // A 4³ block with a one-voxel spur, plus a separate single voxel.
        let mut g = grid_from([12, 8, 8], |i, j, k| {
            let block = (1..5).contains(&i) && (1..5).contains(&j) && (1..5).contains(&k);
            let spur = (5..8).contains(&i) && j == 2 && k == 2;
            let island = i == 10 && j == 6 && k == 6;
            block || spur || island
        });
        g.keep_largest_component();
        assert_eq!(g.count(), 64 + 3);
        g.open();
        // Opening with the cross element rounds the block's edges and corners; its core stays.
        assert!(!g.filled[g.index([6, 2, 2])], "spur survived opening");
        assert!(g.filled[g.index([2, 2, 2])]);
    }
}
