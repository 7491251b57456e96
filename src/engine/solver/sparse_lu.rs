//! Sparse LU without pivoting on a fixed pattern, with the fill computed once from a given
//! elimination order.
//!
//! The matrices factored here are `I − hγ·J` reduced to the velocity block: mechanical
//! systems with positive stiffness and damping, plus creep terms that only add dissipation, so
//! their pivots stay positive and static pivoting is safe. The caller's elimination order
//! (wheelsets, then bogies, then carbodies in train order) keeps the fill inside each vehicle
//! and along the coupler chain, so the cost grows linearly with the consist.

/// A factorization that met a pivot it cannot divide by.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("zero or non-finite pivot {pivot} in row {row}")]
pub struct PivotError {
    /// The pivot's value.
    pub pivot: f64,
    /// Its row (in the elimination order).
    pub row: usize,
}

/// Pattern, fill and storage of a factorization.
#[derive(Clone, Debug)]
pub struct SparseLu {
    n: usize,
    /// Old index → position in the elimination order.
    iperm: Vec<usize>,
    /// Row starts of the permuted, filled pattern (CSR).
    row_ptr: Vec<usize>,
    /// Column indices (permuted), sorted within each row; 32 bits to halve the index traffic
    /// of the factorization and the solves.
    cols: Vec<u32>,
    /// Index of the diagonal entry in each row.
    diag: Vec<usize>,
    /// For each row i and each k in its L part (in order), where each entry of U's row k lands
    /// in row i, as offsets from the row's start: the elimination then updates the stored
    /// values in place instead of scattering each row into a dense buffer and back.
    fill_targets: Vec<u32>,
    /// Matrix values, then factor values after `factor`.
    vals: Vec<f64>,
    tmp: Vec<f64>,
}

impl SparseLu {
    /// Builds the symbolic factorization of an `n × n` matrix whose nonzeros are `entries`
    /// (old indices), eliminated in `order` (order[k] = old index eliminated k-th). The
    /// diagonal is always part of the pattern.
    pub fn new(n: usize, entries: impl Iterator<Item = (usize, usize)>, order: &[usize]) -> Self {
        assert_eq!(order.len(), n, "elimination order must be a permutation");
        let mut iperm = vec![usize::MAX; n];
        for (k, &o) in order.iter().enumerate() {
            iperm[o] = k;
        }
        assert!(iperm.iter().all(|&k| k != usize::MAX), "elimination order must be a permutation");
        // Symmetric adjacency in permuted indices; fill by graph elimination.
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (r, c) in entries {
            let (a, b) = (iperm[r], iperm[c]);
            if a != b {
                adj[a].push(b);
                adj[b].push(a);
            }
        }
        for a in adj.iter_mut() {
            a.sort_unstable();
            a.dedup();
        }
        // Higher neighbours of each node after elimination (the structure of U's rows).
        let mut upper: Vec<Vec<usize>> = vec![Vec::new(); n];
        for k in 0..n {
            let hi: Vec<usize> = adj[k].iter().copied().filter(|&j| j > k).collect();
            // Eliminating k joins all its higher neighbours into a clique; it is enough to
            // hand k's higher set to its lowest higher neighbour (the elimination tree parent).
            if let Some(&parent) = hi.first() {
                let mut merged: Vec<usize> = adj[parent].clone();
                merged.extend(hi.iter().copied().filter(|&j| j != parent));
                merged.sort_unstable();
                merged.dedup();
                adj[parent] = merged;
            }
            upper[k] = hi;
        }
        // Rows of L: lower neighbours. Row i of the filled pattern = {j < i: i ∈ upper[j]} ∪ {i} ∪ upper[i].
        let mut lower: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, u) in upper.iter().enumerate() {
            for &i in u {
                lower[i].push(k);
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut cols: Vec<u32> = Vec::new();
        let mut diag = Vec::with_capacity(n);
        row_ptr.push(0);
        for i in 0..n {
            lower[i].sort_unstable();
            cols.extend(lower[i].iter().map(|&c| c as u32));
            diag.push(cols.len());
            cols.push(i as u32);
            cols.extend(upper[i].iter().map(|&c| c as u32));
            row_ptr.push(cols.len());
        }
        let mut fill_targets = Vec::new();
        for i in 0..n {
            let (s, d, e) = (row_ptr[i], diag[i], row_ptr[i + 1]);
            let row = &cols[s..e];
            for &k in &cols[s..d] {
                let k = k as usize;
                for &c in &cols[diag[k] + 1..row_ptr[k + 1]] {
                    let at = row.binary_search(&c).expect("the fill closes every elimination update");
                    fill_targets.push(at as u32);
                }
            }
        }
        let nnz = cols.len();
        Self { n, iperm, row_ptr, cols, diag, fill_targets, vals: vec![0.0; nnz], tmp: vec![0.0; n] }
    }

    /// Number of stored entries (the filled pattern).
    pub fn nnz(&self) -> usize {
        self.vals.len()
    }

    /// Old index → position in the elimination order.
    pub fn iperm(&self) -> &[usize] {
        &self.iperm
    }

    /// Dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Storage index of old entry (r, c), if it is in the pattern.
    pub fn index_of(&self, r: usize, c: usize) -> Option<usize> {
        let (i, j) = (self.iperm[r], self.iperm[c] as u32);
        let row = &self.cols[self.row_ptr[i]..self.row_ptr[i + 1]];
        row.binary_search(&j).ok().map(|p| self.row_ptr[i] + p)
    }

    /// Values in storage order, to be filled before `factor` (zero them first).
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.vals
    }

    /// Factors in place. Fails on a zero or non-finite pivot.
    ///
    /// The same operations in the same order as a row-by-row elimination through a dense
    /// work row (row i's entries updated by U's rows k in increasing k), so the factors are
    /// bit-for-bit those of that scheme.
    pub fn factor(&mut self) -> Result<(), PivotError> {
        let (row_ptr, cols, diag) = (&self.row_ptr, &self.cols, &self.diag);
        let mut next_target = 0usize;
        for i in 0..self.n {
            let (s, d, e) = (row_ptr[i], diag[i], row_ptr[i + 1]);
            // Rows above i are final: read them while eliminating row i in place.
            let (done, rest) = self.vals.split_at_mut(s);
            let row = &mut rest[..e - s];
            for p in 0..d - s {
                let k = cols[s + p] as usize;
                let l = row[p] / done[diag[k]];
                row[p] = l;
                let (ks, ke) = (diag[k] + 1, row_ptr[k + 1]);
                let targets = &self.fill_targets[next_target..next_target + (ke - ks)];
                next_target += ke - ks;
                for (&at, &u) in targets.iter().zip(&done[ks..ke]) {
                    row[at as usize] -= l * u;
                }
            }
            let p = row[d - s];
            if p == 0.0 || !p.is_finite() {
                return Err(PivotError { pivot: p, row: i });
            }
        }
        Ok(())
    }

    /// Solves A x = b in place (old indices) after `factor`.
    pub fn solve(&mut self, b: &mut [f64]) {
        let mut x = std::mem::take(&mut self.tmp);
        for (&k, &bo) in self.iperm.iter().zip(b.iter()) {
            x[k] = bo;
        }
        self.solve_permuted(&mut x);
        for (&k, bo) in self.iperm.iter().zip(b.iter_mut()) {
            *bo = x[k];
        }
        self.tmp = x;
    }

    /// Solves A x = b in place with b and x in the elimination order (`x[iperm[i]]` is old
    /// component i), for callers that build the right-hand side there directly.
    pub fn solve_permuted(&self, x: &mut [f64]) {
        let (row_ptr, cols, diag, vals) = (&self.row_ptr, &self.cols, &self.diag, &self.vals);
        // Rows as (start, diagonal, end) by zipped windows: no bounds check per row on the
        // pattern's own arrays.
        let rows = || row_ptr.windows(2).zip(diag).enumerate();
        for (i, (ptr, &d)) in rows() {
            let s = ptr[0];
            let acc: f64 = cols[s..d].iter().zip(&vals[s..d]).map(|(&c, &v)| v * x[c as usize]).sum();
            x[i] -= acc;
        }
        for (i, (ptr, &d)) in rows().rev() {
            let e = ptr[1];
            let acc: f64 = cols[d + 1..e].iter().zip(&vals[d + 1..e]).map(|(&c, &v)| v * x[c as usize]).sum();
            x[i] = (x[i] - acc) / vals[d];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_random_sparse_system_in_any_order() {
        // A diagonally dominant arrow-and-band matrix.
        let n = 12;
        let mut dense = vec![vec![0.0; n]; n];
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / (1u64 << 31) as f64) - 0.5
        };
        for i in 0..n {
            dense[i][i] = 10.0 + rnd();
            if i + 1 < n {
                dense[i][i + 1] = rnd();
                dense[i + 1][i] = rnd();
            }
            dense[i][n - 1] = rnd();
            dense[n - 1][i] = rnd();
            dense[n - 1][n - 1] = 20.0;
        }
        let entries: Vec<(usize, usize)> =
            (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).filter(|&(i, j)| dense[i][j] != 0.0).collect();
        let order: Vec<usize> = (0..n).rev().collect();
        let mut lu = SparseLu::new(n, entries.iter().copied(), &order);
        for &(i, j) in &entries {
            let p = lu.index_of(i, j).unwrap();
            lu.values_mut()[p] = dense[i][j];
        }
        lu.factor().unwrap();
        let x_true: Vec<f64> = (0..n).map(|i| i as f64 - 3.0).collect();
        let mut b: Vec<f64> = (0..n).map(|i| (0..n).map(|j| dense[i][j] * x_true[j]).sum()).collect();
        lu.solve(&mut b);
        for i in 0..n {
            assert!((b[i] - x_true[i]).abs() < 1e-12, "{i}: {} vs {}", b[i], x_true[i]);
        }
    }
    /// The elimination through a dense work row that `factor` replaced, on the same pattern.
    fn factor_through_work_row(lu: &SparseLu, vals: &mut [f64]) {
        let mut work = vec![0.0; lu.n];
        for i in 0..lu.n {
            let (s, d, e) = (lu.row_ptr[i], lu.diag[i], lu.row_ptr[i + 1]);
            for p in s..e {
                work[lu.cols[p] as usize] = vals[p];
            }
            for p in s..d {
                let k = lu.cols[p] as usize;
                let l = work[k] / vals[lu.diag[k]];
                work[k] = l;
                for q in lu.diag[k] + 1..lu.row_ptr[k + 1] {
                    work[lu.cols[q] as usize] -= l * vals[q];
                }
            }
            for p in s..e {
                vals[p] = work[lu.cols[p] as usize];
                work[lu.cols[p] as usize] = 0.0;
            }
        }
    }

    #[test]
    fn in_place_factors_are_bitwise_those_of_the_work_row_elimination() {
        let mut seed = 987654321u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for trial in 0..20 {
            let n = 5 + trial * 3;
            // A random sparse pattern with a dominant diagonal and a random elimination order.
            let mut entries = Vec::new();
            for i in 0..n {
                for j in 0..n {
                    if i != j && rnd() < 0.15 {
                        entries.push((i, j, rnd() - 0.5));
                    }
                }
                entries.push((i, i, n as f64 + rnd()));
            }
            let mut order: Vec<usize> = (0..n).collect();
            for k in (1..n).rev() {
                order.swap(k, (rnd() * (k + 1) as f64) as usize % (k + 1));
            }
            let mut lu = SparseLu::new(n, entries.iter().map(|&(i, j, _)| (i, j)), &order);
            for &(i, j, v) in &entries {
                let p = lu.index_of(i, j).unwrap();
                lu.values_mut()[p] = v;
            }
            let mut reference = lu.vals.clone();
            factor_through_work_row(&lu, &mut reference);
            lu.factor().unwrap();
            let fill = lu.nnz() - entries.len();
            for (p, (a, b)) in lu.vals.iter().zip(&reference).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "trial {trial} (n {n}, fill {fill}), entry {p}: {a} vs {b}");
            }
        }
    }
}
