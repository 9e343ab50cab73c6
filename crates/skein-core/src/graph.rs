//! The communication graph of Sect. 2.2 and the matrix 𝓛 used by eq. (12).
//!
//! Vertices are the virtual leader 0 and the followers 1..=N. Follower–follower links are
//! undirected (agents in communication range share information both ways, Sect. 4.2); the leader
//! links a_i0 say which followers have access to the virtual leader's state x₀.
//!
//! The paper's "Laplacian" has l_ij = −a_ij for i ≠ j (the sign is lost in the text; with
//! l_ij = +a_ij the matrix is not the one whose minimum eigenvalue appears in Theorem 1) and
//! l_ii = Σ_{j=0..N} a_ij, i.e. it already includes the leader links: 𝓛 = L_ff + diag(a_i0). It is
//! symmetric positive definite exactly when every follower is connected to the leader, and the
//! gain condition of Theorem 1 reads μ ≥ 1 / (2 λ_min(𝓛)).

use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Identifier of a vertex of the communication graph: 0 is the virtual leader, followers are 1..=N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct AgentId(pub u32);

impl AgentId {
    /// The virtual leader.
    pub const LEADER: AgentId = AgentId(0);
    /// Zero-based follower index (agent i ↦ i − 1). Panics for the leader.
    pub fn index(self) -> usize {
        assert!(self.0 > 0, "the virtual leader has no follower index");
        self.0 as usize - 1
    }
    /// The follower with zero-based index `i`.
    pub fn from_index(i: usize) -> Self {
        AgentId(i as u32 + 1)
    }
}

/// A set of followers (a bit per follower, 64 per word), compact on the wire. Used for who a
/// common region covers and whose proposals an agreement has heard (Sect. 3.2 under faults).
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct AgentSet(pub Vec<u64>);

impl AgentSet {
    /// The set {id}.
    pub fn only(id: AgentId) -> Self {
        let mut s = Self::default();
        s.insert(id);
        s
    }
    /// Adds a follower.
    pub fn insert(&mut self, id: AgentId) {
        let i = id.index();
        if self.0.len() <= i / 64 {
            self.0.resize(i / 64 + 1, 0);
        }
        self.0[i / 64] |= 1 << (i % 64);
    }
    /// Whether a follower is in the set.
    pub fn contains(&self, id: AgentId) -> bool {
        let i = id.index();
        self.0.get(i / 64).is_some_and(|w| w & (1 << (i % 64)) != 0)
    }
    /// Adds every member of `other`; returns whether the set grew.
    pub fn union_with(&mut self, other: &AgentSet) -> bool {
        if self.0.len() < other.0.len() {
            self.0.resize(other.0.len(), 0);
        }
        let mut grew = false;
        for (w, o) in self.0.iter_mut().zip(&other.0) {
            grew |= *o & !*w != 0;
            *w |= o;
        }
        grew
    }
    /// Whether every member of `other` is in this set.
    pub fn contains_all(&self, other: &AgentSet) -> bool {
        other.0.iter().enumerate().all(|(k, o)| o & !self.0.get(k).copied().unwrap_or(0) == 0)
    }
    /// The members, in order.
    pub fn members(&self) -> impl Iterator<Item = AgentId> + '_ {
        self.0.iter().enumerate().flat_map(|(k, w)| {
            (0..64).filter(move |b| w & (1u64 << b) != 0).map(move |b| AgentId::from_index(64 * k + b))
        })
    }
    /// Number of members.
    pub fn len(&self) -> usize {
        self.0.iter().map(|w| w.count_ones() as usize).sum()
    }
    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl std::fmt::Display for AgentId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Why a graph is unusable for eq. (12).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GraphError {
    /// An edge names an agent that does not exist.
    #[error("edge ({0}, {1}) names an agent outside 1..={2}")]
    UnknownAgent(u32, u32, usize),
    /// An edge from an agent to itself.
    #[error("self-loop on agent {0}")]
    SelfLoop(u32),
    /// Some followers cannot be reached from the leader.
    #[error("followers {0:?} are not connected to the virtual leader (through leader links and follower edges)")]
    Disconnected(Vec<u32>),
    /// No follower has a leader link.
    #[error("no follower has a link to the virtual leader (leader_links is empty)")]
    NoLeaderLink,
    /// μ violates Theorem 1's condition.
    #[error("mu = {mu} is below the smallest admissible value 1/(2*lambda_min(L)) = {}; use mu >= {}", round_up(*mu_min), round_up(*mu_min))]
    MuTooSmall {
        /// The given μ.
        mu: f64,
        /// 1 / (2 λ_min(𝓛)).
        mu_min: f64,
    },
}

/// Largest team whose λ_min is computed by a dense eigen-decomposition (bit for bit what the
/// shipped scenarios have always used); beyond it the sparse method.
pub const DENSE_LAMBDA_MAX_N: usize = 400;

/// `x` rounded *up* to 4 significant digits (a bound printed this way is safe to copy).
fn round_up(x: f64) -> f64 {
    if !x.is_finite() || x <= 0.0 {
        return x;
    }
    let scale = 10f64.powi(3 - x.log10().floor() as i32);
    let r = (x * scale - 1e-9).ceil() / scale;
    // Division may land a hair below x; the bound must not.
    if r < x {
        x
    } else {
        r
    }
}

/// Undirected follower graph plus leader links (unit weights, as in the paper).
#[derive(Debug, Clone, PartialEq)]
pub struct CommGraph {
    n: usize,
    /// neighbours[i] = sorted follower ids adjacent to follower i+1.
    neighbours: Vec<Vec<AgentId>>,
    /// leader_link[i] = a_{i0} for follower i+1.
    leader_link: Vec<bool>,
}

impl CommGraph {
    /// Builds the graph from explicit undirected follower edges and the followers linked to the leader.
    pub fn from_edges(n: usize, edges: &[(u32, u32)], leader_links: &[u32]) -> Result<Self, GraphError> {
        let mut neighbours = vec![Vec::new(); n];
        for &(i, j) in edges {
            if i == 0 || j == 0 || i as usize > n || j as usize > n {
                return Err(GraphError::UnknownAgent(i, j, n));
            }
            if i == j {
                return Err(GraphError::SelfLoop(i));
            }
            neighbours[i as usize - 1].push(AgentId(j));
            neighbours[j as usize - 1].push(AgentId(i));
        }
        for nb in &mut neighbours {
            nb.sort();
            nb.dedup();
        }
        let mut leader_link = vec![false; n];
        for &i in leader_links {
            if i == 0 || i as usize > n {
                return Err(GraphError::UnknownAgent(0, i, n));
            }
            leader_link[i as usize - 1] = true;
        }
        let g = Self { n, neighbours, leader_link };
        g.validate_connected()?;
        Ok(g)
    }

    /// Builds the graph by communication radius (m): followers i, j are linked when
    /// ‖p_i − p_j‖ ≤ radius at the given positions.
    pub fn from_radius(positions: &[Vector3<f64>], radius: f64, leader_links: &[u32]) -> Result<Self, GraphError> {
        let mut edges = Vec::new();
        for i in 0..positions.len() {
            for j in (i + 1)..positions.len() {
                if (positions[i] - positions[j]).norm() <= radius {
                    edges.push((i as u32 + 1, j as u32 + 1));
                }
            }
        }
        Self::from_edges(positions.len(), &edges, leader_links)
    }

    fn validate_connected(&self) -> Result<(), GraphError> {
        if !self.leader_link.iter().any(|&l| l) {
            return Err(GraphError::NoLeaderLink);
        }
        let mut seen = self.leader_link.clone();
        let mut stack: Vec<usize> = (0..self.n).filter(|&i| seen[i]).collect();
        while let Some(i) = stack.pop() {
            for nb in &self.neighbours[i] {
                let k = nb.index();
                if !seen[k] {
                    seen[k] = true;
                    stack.push(k);
                }
            }
        }
        let unreached: Vec<u32> = (0..self.n).filter(|&i| !seen[i]).map(|i| i as u32 + 1).collect();
        if unreached.is_empty() {
            Ok(())
        } else {
            Err(GraphError::Disconnected(unreached))
        }
    }

    /// Number of followers N.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Follower neighbours of agent `id` (sorted), i.e. the j with a_ij = 1.
    pub fn neighbours(&self, id: AgentId) -> &[AgentId] {
        &self.neighbours[id.index()]
    }

    /// a_i0: whether follower `id` has access to the virtual leader's state.
    pub fn has_leader_link(&self, id: AgentId) -> bool {
        self.leader_link[id.index()]
    }

    /// Whether followers i and j are linked.
    pub fn linked(&self, i: AgentId, j: AgentId) -> bool {
        self.neighbours[i.index()].binary_search(&j).is_ok()
    }

    /// Hop distances from follower `id` to every follower (None: unreachable), by BFS.
    pub fn hops_from(&self, id: AgentId) -> Vec<Option<usize>> {
        let mut dist = vec![None; self.n];
        let mut queue = std::collections::VecDeque::new();
        dist[id.index()] = Some(0);
        queue.push_back(id.index());
        while let Some(i) = queue.pop_front() {
            let d = dist[i].unwrap_or(0);
            for &j in &self.neighbours[i] {
                if dist[j.index()].is_none() {
                    dist[j.index()] = Some(d + 1);
                    queue.push_back(j.index());
                }
            }
        }
        dist
    }

    /// The diameter of the follower graph in hops (the rounds Algorithm 1 needs for every agent
    /// to hold the common region); None if the follower graph is disconnected.
    pub fn diameter(&self) -> Option<usize> {
        let mut d = 0;
        for i in 0..self.n {
            for h in self.hops_from(AgentId::from_index(i)) {
                d = d.max(h?);
            }
        }
        Some(d)
    }

    /// Undirected follower edges (i < j).
    pub fn edges(&self) -> Vec<(AgentId, AgentId)> {
        let mut e = Vec::new();
        for (i, nb) in self.neighbours.iter().enumerate() {
            for &j in nb {
                if j.index() > i {
                    e.push((AgentId::from_index(i), j));
                }
            }
        }
        e
    }

    /// 𝓛 = L_ff + diag(a_i0) (N×N, symmetric).
    pub fn laplacian(&self) -> DMatrix<f64> {
        let mut l = DMatrix::<f64>::zeros(self.n, self.n);
        for i in 0..self.n {
            let mut deg = if self.leader_link[i] { 1.0 } else { 0.0 };
            for nb in &self.neighbours[i] {
                l[(i, nb.index())] = -1.0;
                deg += 1.0;
            }
            l[(i, i)] = deg;
        }
        l
    }

    /// λ_min(𝓛) (> 0 for a validated graph): a dense eigen-decomposition up to
    /// [`DENSE_LAMBDA_MAX_N`] followers, the sparse [`Self::lambda_min_sparse`] beyond (a dense
    /// one of 10 000 followers takes minutes and 1.6 GB).
    pub fn lambda_min(&self) -> f64 {
        if self.n <= DENSE_LAMBDA_MAX_N {
            self.laplacian().symmetric_eigenvalues().min()
        } else {
            self.lambda_min_sparse()
        }
    }

    /// y = 𝓛 x without forming 𝓛 (O(edges)).
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        for i in 0..self.n {
            let mut v = if self.leader_link[i] { x[i] } else { 0.0 };
            for nb in &self.neighbours[i] {
                v += x[i] - x[nb.index()];
            }
            y[i] = v;
        }
    }

    /// λ_min(𝓛) by inverse iteration with conjugate-gradient solves, in O(edges) memory. 𝓛 of
    /// a graph connected to the leader is an irreducible non-singular M-matrix, so 𝓛⁻¹ is
    /// positive and its dominant eigenvector (λ_min's) is positive: the iteration starts from
    /// the all-ones vector and converges at the rate λ₁/λ₂; the Rayleigh quotient doubles the
    /// digits. Stops when it changes by less than 1e-13 relative (at most 500 iterations).
    /// Returns 0 for a graph that is not connected to the leader (𝓛 singular).
    pub fn lambda_min_sparse(&self) -> f64 {
        let n = self.n;
        if n == 0 {
            return f64::INFINITY;
        }
        let mut x = vec![1.0 / (n as f64).sqrt(); n];
        let mut ax = vec![0.0; n];
        let mut lambda = f64::INFINITY;
        for _ in 0..500 {
            let Some(z) = self.solve_cg(&x) else { return 0.0 };
            let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(norm.is_finite() && norm > 0.0) {
                return 0.0;
            }
            x.iter_mut().zip(&z).for_each(|(xi, zi)| *xi = zi / norm);
            self.apply(&x, &mut ax);
            let rq: f64 = x.iter().zip(&ax).map(|(a, b)| a * b).sum();
            let done = (lambda - rq).abs() <= 1e-13 * rq.abs();
            lambda = rq;
            if done {
                break;
            }
        }
        lambda
    }

    /// 𝓛 z = b by conjugate gradients to 1e-12 relative residual; `None` if it breaks down.
    fn solve_cg(&self, b: &[f64]) -> Option<Vec<f64>> {
        let n = self.n;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let mut z = vec![0.0; n];
        let mut r = b.to_vec();
        let mut p = r.clone();
        let mut ap = vec![0.0; n];
        let b2 = dot(b, b);
        let mut rr = b2;
        for _ in 0..(20 * n).max(1000) {
            if rr <= 1e-24 * b2 {
                return Some(z);
            }
            self.apply(&p, &mut ap);
            let pap = dot(&p, &ap);
            if pap.is_nan() || pap <= 0.0 {
                return None;
            }
            let alpha = rr / pap;
            for i in 0..n {
                z[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
            }
            let rr_new = dot(&r, &r);
            let beta = rr_new / rr;
            rr = rr_new;
            for i in 0..n {
                p[i] = r[i] + beta * p[i];
            }
        }
        Some(z)
    }

    /// The smallest admissible μ of Theorem 1: 1 / (2 λ_min(𝓛)).
    pub fn mu_min(&self) -> f64 {
        1.0 / (2.0 * self.lambda_min())
    }

    /// Checks μ ≥ 1/(2 λ_min(𝓛)).
    pub fn check_mu(&self, mu: f64) -> Result<(), GraphError> {
        let mu_min = self.mu_min();
        // A relative slack of 1e-12 so that μ given as exactly the printed bound is accepted.
        if mu.is_finite() && mu >= mu_min * (1.0 - 1e-12) {
            Ok(())
        } else {
            Err(GraphError::MuTooSmall { mu, mu_min })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_of_four_with_one_leader_link() {
        let g = CommGraph::from_edges(4, &[(1, 2), (2, 3), (3, 4), (4, 1)], &[1]).unwrap();
        let l = g.laplacian();
        assert_eq!(l[(0, 0)], 3.0);
        assert_eq!(l[(1, 1)], 2.0);
        assert_eq!(l[(0, 1)], -1.0);
        assert_eq!(l[(0, 2)], 0.0);
        assert!((l.clone() - l.transpose()).norm() == 0.0);
        let lm = g.lambda_min();
        assert!(lm > 0.0 && lm < 1.0);
        assert!(g.check_mu(g.mu_min()).is_ok());
        assert!(matches!(g.check_mu(g.mu_min() * 0.99), Err(GraphError::MuTooSmall { .. })));
        let e = GraphError::MuTooSmall { mu: 0.3, mu_min: 0.49999999999999944 };
        assert_eq!(
            e.to_string(),
            "mu = 0.3 is below the smallest admissible value 1/(2*lambda_min(L)) = 0.5; use mu >= 0.5"
        );
        let e = GraphError::MuTooSmall { mu: 0.3, mu_min: 0.41421356 };
        assert!(e.to_string().ends_with("use mu >= 0.4143"), "{e}");
        assert!(g.check_mu(round_up(g.mu_min())).is_ok(), "the printed bound is accepted");
    }

    /// The sparse λ_min agrees with the dense eigen-decomposition on random connected graphs
    /// (rings with chords, few leader links: small, clustered spectra are the hard case).
    #[test]
    fn sparse_lambda_min_matches_the_dense_one() {
        let mut seed = 0x9e3779b97f4a7c15u64;
        let mut rnd = |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        for n in [5usize, 40, 150, 300] {
            let mut edges: Vec<(u32, u32)> = (1..n as u32).map(|i| (i, i + 1)).collect();
            for _ in 0..n / 3 {
                let (a, b) = (1 + rnd(n as u64) as u32, 1 + rnd(n as u64) as u32);
                if a != b && !edges.contains(&(a, b)) && !edges.contains(&(b, a)) {
                    edges.push((a, b));
                }
            }
            let links: Vec<u32> = vec![1, 1 + rnd(n as u64) as u32];
            let g = CommGraph::from_edges(n, &edges, &links).unwrap();
            let dense = g.laplacian().symmetric_eigenvalues().min();
            let sparse = g.lambda_min_sparse();
            assert!((dense - sparse).abs() <= 1e-9 * dense, "n = {n}: dense {dense}, sparse {sparse}");
        }
    }

    /// 10 000 followers on a 100 × 100 grid: λ_min in well under a second of work and O(edges)
    /// memory (a dense decomposition takes minutes and 1.6 GB).
    #[test]
    fn lambda_min_of_ten_thousand_followers_is_sparse_and_fast() {
        let side = 100u32;
        let id = |r: u32, c: u32| r * side + c + 1;
        let mut edges = Vec::new();
        for r in 0..side {
            for c in 0..side {
                if c + 1 < side {
                    edges.push((id(r, c), id(r, c + 1)));
                }
                if r + 1 < side {
                    edges.push((id(r, c), id(r + 1, c)));
                }
            }
        }
        let g = CommGraph::from_edges((side * side) as usize, &edges, &[1]).unwrap();
        let t = std::time::Instant::now();
        let l = g.lambda_min();
        assert!(l > 0.0 && l < 1e-2, "{l}");
        assert!(t.elapsed().as_secs_f64() < 30.0, "{:?}", t.elapsed());
    }

    #[test]
    fn complete_graph_all_leader_links_has_lambda_min_one() {
        let mut e = vec![];
        for i in 1..=4 {
            for j in (i + 1)..=4 {
                e.push((i, j));
            }
        }
        let g = CommGraph::from_edges(4, &e, &[1, 2, 3, 4]).unwrap();
        // L_ff of K4 has eigenvalues {0,4,4,4}; plus I gives {1,5,5,5}.
        assert!((g.lambda_min() - 1.0).abs() < 1e-12);
        assert!((g.mu_min() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn disconnected_follower_is_named() {
        let err = CommGraph::from_edges(4, &[(1, 2), (2, 3)], &[1]).unwrap_err();
        assert_eq!(err, GraphError::Disconnected(vec![4]));
        assert_eq!(CommGraph::from_edges(2, &[(1, 2)], &[]).unwrap_err(), GraphError::NoLeaderLink);
        assert!(matches!(CommGraph::from_edges(2, &[(1, 3)], &[1]), Err(GraphError::UnknownAgent(1, 3, 2))));
        assert!(matches!(CommGraph::from_edges(2, &[(1, 1)], &[1]), Err(GraphError::SelfLoop(1))));
    }

    #[test]
    fn radius_graph() {
        let p = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0), Vector3::new(3.0, 0.0, 0.0)];
        let g = CommGraph::from_radius(&p, 1.5, &[1]);
        assert_eq!(g.unwrap_err(), GraphError::Disconnected(vec![3]));
        let g = CommGraph::from_radius(&p, 2.0, &[1]).unwrap();
        assert_eq!(g.edges(), vec![(AgentId(1), AgentId(2)), (AgentId(2), AgentId(3))]);
    }
}
