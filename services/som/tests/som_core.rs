//! SOM core: the reference QE (MiniSom 2.3.6 / somoclu 1.7.6), topographic order, schedules,
//! equation (3), initialisation, quality measures, save/load.

use biomim_sim_sonar::rng::SplitMix64;
use biomim_sim_sonar::Rng;
use biomim_som::io;
use biomim_som::som::{principal_components, BmuSearch};
use biomim_som::*;

fn uniform_2d(n: usize, seed: u64) -> Data {
    let mut rng = Rng::new(seed);
    Data::new(2, (0..2 * n).map(|_| rng.uniform()).collect()).unwrap()
}

/// The data of `bench/som/make_fixture.py`, regenerated bit for bit.
fn fixture_data(n: usize, dim: usize, k: usize, seed: u64) -> Data {
    let mut g = SplitMix64(seed);
    let centres: Vec<Vec<f64>> = (0..k).map(|_| (0..dim).map(|_| g.next_f64()).collect()).collect();
    let mut v = Vec::with_capacity(n * dim);
    for i in 0..n {
        for d in 0..dim {
            v.push(centres[i % k][d] + 0.25 * (g.next_f64() - 0.5));
        }
    }
    Data::new(dim, v).unwrap()
}

#[test]
fn batch_qe_agrees_with_minisom_and_somoclu_within_1_percent() {
    let text = include_str!("fixtures/reference_qe.json");
    let f: serde_json::Value = serde_json::from_str(text).unwrap();
    let num = |k: &str| f[k].as_f64().unwrap();
    let (n, dim, cols, rows, epochs) = (num("n") as usize, num("dim") as usize, num("cols") as usize, num("rows") as usize, num("epochs") as usize);
    let data = fixture_data(n, dim, num("clusters") as usize, num("seed") as u64);
    // The generator really is the fixture's: the same first sample (to serde_json's parse
    // precision, 1 ulp).
    let first: Vec<f64> = f["first_sample"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    for (a, b) in data.row(0).iter().zip(&first) {
        assert!((a - b).abs() <= 2e-16 * b.abs(), "{a} vs {b}");
    }
    let init = data.values[..cols * rows * dim].to_vec();
    let mut som = Som::from_weights(cols, rows, dim, Lattice::Rectangular, Neighbourhood::Gaussian, init).unwrap();
    let qe0 = som.quantization_error(&data).unwrap();
    assert!((qe0 / num("qe_initial") - 1.0).abs() < 1e-9, "initial QE {qe0}");
    let cfg = BatchConfig { epochs, radius: Schedule::linear(num("sigma_start"), num("sigma_end")), learning_rate: Schedule::constant(1.0) };
    som.train_batch(&data, &cfg, None).unwrap();
    let qe = som.quantization_error(&data).unwrap();
    for reference in ["qe_minisom", "qe_somoclu"] {
        let rel = qe / num(reference) - 1.0;
        eprintln!("QE {qe:.6} vs {reference} {:.6}: {:+.4} %", num(reference), 100.0 * rel);
        assert!(rel.abs() < 0.01, "QE {qe} vs {reference} {}", num(reference));
    }
}

#[test]
fn topographic_error_on_a_uniform_square_is_small() {
    // 2-D uniform data on a 10×10 map: a well-ordered map has few non-adjacent best pairs.
    // Bound (ours, stated): TE < 0.05 for the batch map and < 0.10 for online training.
    let data = uniform_2d(2000, 3);
    for lattice in [Lattice::Rectangular, Lattice::Hexagonal] {
        let mut som = Som::new(10, 10, 2, lattice, Neighbourhood::Gaussian).unwrap();
        som.init(Init::Random, &data, 1).unwrap();
        let te0 = som.topographic_error(&data).unwrap();
        let cfg = BatchConfig { epochs: 30, radius: Schedule::exponential(5.0, 0.8), learning_rate: Schedule::constant(1.0) };
        som.train_batch(&data, &cfg, None).unwrap();
        let te = som.topographic_error(&data).unwrap();
        let qe = som.quantization_error(&data).unwrap();
        assert!(te < 0.05, "{lattice:?}: batch TE {te} (random init {te0})");
        assert!(te0 > 0.5, "random weights should be disordered: TE {te0}");
        // 100 nodes on a unit square: the mean distance to the nearest node of a regular grid is
        // about 0.038; allow twice that.
        assert!(qe < 0.08, "{lattice:?}: QE {qe}");
        let mut online = Som::new(10, 10, 2, lattice, Neighbourhood::Gaussian).unwrap();
        online.init(Init::Random, &data, 1).unwrap();
        let oc = OnlineConfig { steps: 40_000, alpha: Schedule::linear(0.5, 0.01), radius: Schedule::exponential(5.0, 0.5), seed: 4 };
        online.train_online(&data, &oc, None).unwrap();
        let te = online.topographic_error(&data).unwrap();
        assert!(te < 0.10, "{lattice:?}: online TE {te}");
        assert!(online.quantization_error(&data).unwrap() < 0.08);
    }
}

#[test]
fn bubble_update_is_equation_3() {
    // One online step with the bubble: nodes within σ of the winner move by α(x − m), the rest
    // do not move at all.
    let data = Data::new(2, vec![5.0, 5.0]).unwrap();
    let w: Vec<f64> = (0..25).flat_map(|k| [(k / 5) as f64 * 0.1, (k % 5) as f64 * 0.1]).collect();
    let mut som = Som::from_weights(5, 5, 2, Lattice::Rectangular, Neighbourhood::Bubble, w.clone()).unwrap();
    let c = som.winner(&[5.0, 5.0]);
    assert_eq!(c, 24, "the node nearest (5, 5) is (4, 4)");
    let cfg = OnlineConfig { steps: 1, alpha: Schedule::constant(0.5), radius: Schedule::constant(1.0), seed: 0 };
    som.train_online(&data, &cfg, None).unwrap();
    for k in 0..25 {
        let (x, y) = ((k / 5) as i64, (k % 5) as i64);
        let inside = (x - 4).pow(2) + (y - 4).pow(2) <= 1;
        for d in 0..2 {
            let before = w[k * 2 + d];
            let after = som.weight(k)[d];
            let expect = if inside { before + 0.5 * (5.0 - before) } else { before };
            assert!((after - expect).abs() < 1e-12, "node {k} dim {d}: {after} vs {expect}");
        }
    }
}

#[test]
fn schedules_hit_their_end_points() {
    for s in [Schedule::linear(10.0, 1.0), Schedule::exponential(10.0, 1.0), Schedule { decay: Decay::Inverse, start: 10.0, end: 1.0 }] {
        assert!((s.at(0, 20) - 10.0).abs() < 1e-12);
        assert!((s.at(19, 20) - 1.0).abs() < 1e-12, "{s:?}");
        assert!(s.at(10, 20) < 10.0 && s.at(10, 20) > 1.0);
    }
    assert!((Schedule::exponential(8.0, 2.0).at(1, 3) - 4.0).abs() < 1e-12);
    assert!((Schedule::linear(8.0, 2.0).at(1, 3) - 5.0).abs() < 1e-12);
}

#[test]
fn pca_finds_the_principal_axes() {
    // Data stretched along (1, 1)/√2 with SD 2 and along (1, −1)/√2 with SD 0.5.
    let mut rng = Rng::new(11);
    let mut v = Vec::new();
    for _ in 0..5000 {
        let (a, b) = (2.0 * rng.normal(), 0.5 * rng.normal());
        v.push((a + b) / 2f64.sqrt() + 3.0);
        v.push((a - b) / 2f64.sqrt() - 1.0);
    }
    let data = Data::new(2, v).unwrap();
    let (mean, pcs) = principal_components(&data, 2, &mut rng);
    assert!((mean[0] - 3.0).abs() < 0.1 && (mean[1] + 1.0).abs() < 0.1);
    assert!((pcs[0].0 - 4.0).abs() < 0.3, "λ1 = {}", pcs[0].0);
    assert!((pcs[1].0 - 0.25).abs() < 0.03, "λ2 = {}", pcs[1].0);
    assert!((pcs[0].1[0].abs() - 0.5f64.sqrt()).abs() < 0.02);
    let dot = pcs[0].1[0] * pcs[1].1[0] + pcs[0].1[1] * pcs[1].1[1];
    assert!(dot.abs() < 1e-6, "eigenvectors orthogonal: {dot}");
    // The PCA-initialised map spans ±1 SD along e1 on its x axis.
    let mut som = Som::new(5, 3, 2, Lattice::Rectangular, Neighbourhood::Gaussian).unwrap();
    som.init(Init::Pca, &data, 1).unwrap();
    let (a, b) = (som.weight(0), som.weight(4 * 3));
    let span = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    assert!((span - 2.0 * 2.0).abs() < 0.3, "x span {span}");
    // Sample init picks data points; random init stays inside the bounding box.
    som.init(Init::Sample, &data, 2).unwrap();
    assert!((0..data.len()).any(|i| data.row(i) == som.weight(7)));
    som.init(Init::Random, &data, 2).unwrap();
    let (lo, hi) = biomim_som::som::bounds(&data);
    assert!(som.weights().chunks(2).all(|w| (0..2).all(|d| w[d] >= lo[d] && w[d] <= hi[d])));
}

#[test]
fn fast_winner_search_matches_the_exact_one() {
    let mut rng = Rng::new(2);
    let w: Vec<f64> = (0..1600 * 8).map(|_| rng.uniform()).collect();
    let som = Som::from_weights(40, 40, 8, Lattice::Rectangular, Neighbourhood::Gaussian, w.clone()).unwrap();
    let search = BmuSearch::new(&w, 1600, 8, None);
    let mut same = 0;
    for _ in 0..2000 {
        let x: Vec<f64> = (0..8).map(|_| rng.uniform()).collect();
        let xf: Vec<f32> = x.iter().map(|&v| v as f32).collect();
        let (a, b) = (som.winner(&x), search.bmu(&xf));
        if a == b {
            same += 1;
        } else {
            // Only a float tie may differ.
            let d = |k: usize| som.weight(k).iter().zip(&x).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
            assert!((d(a) - d(b)).abs() < 1e-5, "winners {a} {b}: {} vs {}", d(a), d(b));
        }
    }
    assert!(same >= 1995, "{same} of 2000 identical winners");
    // A masked search over dims 0..6 equals the exact masked winner.
    let dims: Vec<usize> = (0..6).collect();
    let masked = BmuSearch::new(&w, 1600, 8, Some(&dims));
    let mask: Vec<bool> = (0..8).map(|d| d < 6).collect();
    let x: Vec<f64> = (0..8).map(|_| rng.uniform()).collect();
    let xf: Vec<f32> = x[..6].iter().map(|&v| v as f32).collect();
    assert_eq!(masked.bmu(&xf), som.winner_masked(&x, Some(&mask)).0);
}

#[test]
fn u_matrix_and_hit_map() {
    // Two clusters: the U-matrix is high on the border between them, hits sum to n.
    let mut v = Vec::new();
    let mut rng = Rng::new(8);
    for i in 0..1000 {
        let c = if i % 2 == 0 { 0.0 } else { 10.0 };
        v.push(c + 0.1 * rng.normal());
        v.push(0.1 * rng.normal());
    }
    let data = Data::new(2, v).unwrap();
    let mut som = Som::new(10, 4, 2, Lattice::Rectangular, Neighbourhood::Gaussian).unwrap();
    som.init(Init::Pca, &data, 1).unwrap();
    som.train_batch(&data, &BatchConfig { epochs: 20, radius: Schedule::exponential(3.0, 0.5), learning_rate: Schedule::constant(1.0) }, None).unwrap();
    let hits = som.hit_map(&data).unwrap();
    assert_eq!(hits.iter().sum::<usize>(), 1000);
    let u = som.u_matrix(None);
    let max = u.iter().cloned().fold(0.0, f64::max);
    let min = u.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(max > 10.0 * min, "cluster border stands out: min {min} max {max}");
    // The border nodes (largest U) win no samples.
    let border = u.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(k, _)| k).unwrap();
    assert!(hits[border] < 5, "border node {border} wins {}", hits[border]);
    // Neighbours: 8 inside, 3 in a corner (rectangular); 6 inside (hexagonal).
    assert_eq!(som.neighbours(1 * 4 + 1).len(), 8);
    assert_eq!(som.neighbours(0).len(), 3);
    let hex = Som::new(6, 6, 1, Lattice::Hexagonal, Neighbourhood::Gaussian).unwrap();
    assert_eq!(hex.neighbours(2 * 6 + 2).len(), 6);
    assert_eq!(hex.neighbours(2 * 6 + 3).len(), 6);
}

#[test]
fn save_load_round_trip_and_bad_files() {
    let data = uniform_2d(500, 9);
    let mut som = Som::new(6, 5, 2, Lattice::Hexagonal, Neighbourhood::Bubble).unwrap();
    som.init(Init::Sample, &data, 3).unwrap();
    let dir = std::env::temp_dir().join(format!("biomim-som-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("map.json");
    io::save_som(&p, &som, serde_json::json!({"note": "test"})).unwrap();
    let (back, meta) = io::load_som(&p).unwrap();
    assert_eq!(meta["note"], "test");
    assert_eq!((back.cols(), back.rows(), back.dim(), back.lattice(), back.neighbourhood()), (6, 5, 2, Lattice::Hexagonal, Neighbourhood::Bubble));
    for (a, b) in back.weights().iter().zip(som.weights()) {
        assert!((a - b).abs() <= 1e-15 * b.abs().max(1e-300), "{a} vs {b}");
    }
    for i in 0..data.len() {
        assert_eq!(back.winner(data.row(i)), som.winner(data.row(i)));
    }
    let good = std::fs::read_to_string(&p).unwrap();
    let check = |text: &str, what: &str| {
        let q = dir.join("bad.json");
        std::fs::write(&q, text).unwrap();
        let e = io::load_som(&q).unwrap_err().to_string();
        assert!(e.contains(what), "error `{e}` should mention `{what}`");
        assert!(e.contains("bad.json"), "error `{e}` should name the file");
    };
    check("{ not json", "not a valid map file");
    check(&good.replace("\"version\":1", "\"version\":2"), "version 2");
    check(&good.replace("\"format\":\"biomim-som\"", "\"format\":\"other\""), "format `other`");
    check(&good.replace("\"cols\":6", "\"cols\":7"), "weight rows");
    check(&good.replacen("[[", "[[null,", 1), "not a valid map file");
    check(&good.replace("\"dim\":2", "\"dim\":2,\"extra\":1"), "unknown field");
    let missing = io::load_som(&dir.join("nope.json")).unwrap_err();
    assert!(matches!(missing, SomError::Io { .. }), "{missing}");
    // A plain SOM is not a SOR map.
    assert!(io::load_sor(&p).unwrap_err().to_string().contains("no `sor` part"));
}

#[test]
fn bad_data_is_an_error_not_a_panic() {
    assert!(Data::new(3, vec![1.0, 2.0]).is_err());
    assert!(Data::new(2, vec![1.0, f64::NAN]).is_err());
    assert!(Data::from_rows(&[vec![1.0, 2.0], vec![1.0]]).is_err());
    let mut som = Som::new(3, 3, 2, Lattice::Rectangular, Neighbourhood::Gaussian).unwrap();
    let d3 = Data::new(3, vec![1.0; 9]).unwrap();
    assert!(som.init(Init::Pca, &d3, 0).is_err());
    let d2 = Data::new(2, vec![1.0; 8]).unwrap();
    let bad = BatchConfig { epochs: 3, radius: Schedule::linear(0.0, 1.0), learning_rate: Schedule::constant(1.0) };
    assert!(som.train_batch(&d2, &bad, None).is_err());
    let ok = BatchConfig { epochs: 3, radius: Schedule::linear(2.0, 1.0), learning_rate: Schedule::constant(1.0) };
    assert!(som.train_batch(&d2, &ok, Some(&[1.0, 1.0])).is_err(), "4 samples, 2 evaluations");
    assert!(Som::new(0, 3, 2, Lattice::Rectangular, Neighbourhood::Gaussian).is_err());
    assert!(Som::from_weights(2, 2, 2, Lattice::Rectangular, Neighbourhood::Gaussian, vec![0.0; 7]).is_err());
}

#[test]
fn gaussian_batch_on_hexagonal_lattice_matches_direct_sum() {
    // The separable two-pass smoothing must equal a direct double sum over nodes.
    let data = uniform_2d(300, 21);
    for lattice in [Lattice::Rectangular, Lattice::Hexagonal] {
        let mut a = Som::new(7, 6, 2, lattice, Neighbourhood::Gaussian).unwrap();
        a.init(Init::Sample, &data, 5).unwrap();
        let b = a.clone();
        let cfg = BatchConfig { epochs: 1, radius: Schedule::constant(1.7), learning_rate: Schedule::constant(1.0) };
        a.train_batch(&data, &cfg, None).unwrap();
        // Direct: m_i = Σ_j h(c_j, i) x_j / Σ_j h(c_j, i), winners from the old weights.
        for i in 0..b.nodes() {
            let (mut num, mut den) = ([0.0; 2], 0.0);
            for s in 0..data.len() {
                let c = b.winner(data.row(s));
                let (pc, pi) = (b.position(c), b.position(i));
                let h = (-((pc.0 - pi.0).powi(2) + (pc.1 - pi.1).powi(2)) / (2.0 * 1.7 * 1.7)).exp();
                num[0] += h * data.row(s)[0];
                num[1] += h * data.row(s)[1];
                den += h;
            }
            for d in 0..2 {
                assert!((a.weight(i)[d] - num[d] / den).abs() < 1e-9, "{lattice:?} node {i}");
            }
        }
    }
}
