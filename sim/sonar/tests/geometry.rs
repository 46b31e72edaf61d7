//! Sonar geometry against analytic distances, the 30° cone edge, collisions and tunnelling.

use biomim_sim_sonar::builtin::{self, MapBuilder};
use biomim_sim_sonar::sonar::idx;
use biomim_sim_sonar::*;

const RES: f64 = 0.05;

fn world(map: PixelMap, cfg: WorldConfig, x_px: f64, y_px: f64, theta: f64) -> SonarWorld {
    SonarWorld::new(map, cfg, Pose { x_m: x_px * RES, y_m: y_px * RES, theta }, 1).unwrap()
}

/// A 200×200 px map with a 1-px border, plus extra wall pixels.
fn open_map(extra: &[(usize, usize)]) -> PixelMap {
    let mut m = MapBuilder::new("open", 10.0, 10.0).border(0.05).build();
    for &(i, j) in extra {
        m.set_wall(i, j, true);
    }
    m
}

fn cfg_range(max_px: f64) -> WorldConfig {
    let mut cfg = WorldConfig::default();
    cfg.sonar.max_range_m = max_px * RES;
    cfg
}

#[test]
fn forward_reading_is_the_analytic_distance_to_a_wall() {
    // Wall: every pixel with i >= 80 (centres at x = 80.5, 81.5, ...).
    let mut m = MapBuilder::new("wall", 10.0, 10.0).border(0.05).build();
    for j in 0..200 {
        for i in 80..200 {
            m.set_wall(i, j, true);
        }
    }
    let w = world(m, cfg_range(45.0), 50.5, 100.5, 0.0);
    let r = w.reading_at(w.pose());
    assert!((r.ranges_px[idx::FWD] - 30.0).abs() < 1e-9, "forward {}", r.ranges_px[idx::FWD]);
    // Left-forward cone spans 30°..60°: nearest wall centre (80.5, 100.5 + k) with
    // atan(k / 30) >= 30°, i.e. k >= ceil(30 tan 30°) = 18.
    let k = (30.0 * 30f64.to_radians().tan()).ceil();
    let expect = (30.0f64.powi(2) + k * k).sqrt();
    assert!((r.ranges_px[idx::LEFT_FWD] - expect).abs() < 1e-9, "left-fwd {} vs {expect}", r.ranges_px[idx::LEFT_FWD]);
    assert!((r.ranges_px[idx::RIGHT_FWD] - expect).abs() < 1e-9);
    // Leftward/rightward/backward see nothing within 45 px (the borders are 50 and 99 px away).
    for k in [idx::LEFT, idx::RIGHT, idx::BACK] {
        assert_eq!(r.ranges_px[k], 45.0, "sonar {k} should read max range");
    }
    // Metres are pixels times the resolution.
    for k in 0..6 {
        assert!((r.ranges_m[k] - r.ranges_px[k] * RES).abs() < 1e-12);
    }
}

#[test]
fn sub_pixel_robot_position_gives_exact_distance() {
    let mut m = MapBuilder::new("wall", 10.0, 10.0).border(0.05).build();
    for j in 0..200 {
        m.set_wall(120, j, true);
    }
    // Robot at x = 100.2, y = 80.5: forward distance to centre (120.5, 80.5) is 20.3 px.
    let w = world(m, cfg_range(60.0), 100.2, 80.5, 0.0);
    let r = w.reading_at(w.pose());
    assert!((r.ranges_px[idx::FWD] - 20.3).abs() < 1e-9, "{}", r.ranges_px[idx::FWD]);
}

#[test]
fn cone_edge_includes_14_7_degrees_and_excludes_15_5_degrees() {
    // One wall pixel at offset (19, 5) from the robot's pixel: atan(5/19) = 14.74°, inside.
    let inside = open_map(&[(69, 105)]);
    let w = world(inside, cfg_range(40.0), 50.5, 100.5, 0.0);
    let r = w.reading_at(w.pose());
    assert!((r.ranges_px[idx::FWD] - (19.0f64 * 19.0 + 25.0).sqrt()).abs() < 1e-9);
    // Offset (18, 5): atan(5/18) = 15.52°, outside the forward cone, and outside the
    // left-forward cone (30°..60°) too.
    let outside = open_map(&[(68, 105)]);
    let w = world(outside, cfg_range(40.0), 50.5, 100.5, 0.0);
    let r = w.reading_at(w.pose());
    assert_eq!(r.ranges_px[idx::FWD], 40.0);
    assert_eq!(r.ranges_px[idx::LEFT_FWD], 40.0);
    // The same pixel seen with the robot turned by +1°: now 14.52° off the axis, inside.
    let outside = open_map(&[(68, 105)]);
    let w = world(outside, cfg_range(40.0), 50.5, 100.5, 1f64.to_radians());
    let r = w.reading_at(w.pose());
    assert!((r.ranges_px[idx::FWD] - (18.0f64 * 18.0 + 25.0).sqrt()).abs() < 1e-9);
}

#[test]
fn sonar_directions_follow_the_paper_layout() {
    // Single pixels in each of the six directions at known distances.
    let (cx, cy) = (100usize, 100usize);
    let pix = [
        (cx - 10, cy),      // backward, 10 px
        (cx, cy - 12),      // rightward, 12 px
        (cx + 9, cy - 9),   // right-forward, 9√2
        (cx, cy + 14),      // leftward, 14
        (cx + 11, cy + 11), // left-forward, 11√2
        (cx + 16, cy),      // forward, 16
    ];
    let m = open_map(&pix);
    let w = world(m, cfg_range(50.0), cx as f64 + 0.5, cy as f64 + 0.5, 0.0);
    let r = w.reading_at(w.pose()).ranges_px;
    let expect = [10.0, 12.0, 9.0 * 2f64.sqrt(), 14.0, 11.0 * 2f64.sqrt(), 16.0];
    for k in 0..6 {
        assert!((r[k] - expect[k]).abs() < 1e-9, "sonar {} ({}) = {} want {}", k, SONAR_NAMES[k], r[k], expect[k]);
    }
    // Turn the robot by 90° (facing +y): the leftward pixel is now straight ahead.
    let m = open_map(&pix);
    let w = world(m, cfg_range(50.0), cx as f64 + 0.5, cy as f64 + 0.5, std::f64::consts::FRAC_PI_2);
    let r = w.reading_at(w.pose()).ranges_px;
    assert!((r[idx::FWD] - 14.0).abs() < 1e-9);
    assert!((r[idx::RIGHT] - 16.0).abs() < 1e-9);
    assert!((r[idx::LEFT] - 10.0).abs() < 1e-9);
}

#[test]
fn cone_reading_matches_brute_force_on_random_poses() {
    // Brute force over every pixel of the map, on a cluttered built-in map.
    let map = builtin::test_office();
    let cfg = WorldConfig::default();
    let mut rng = Rng::new(5);
    let max_px = cfg.sonar.max_range_m / RES;
    for _ in 0..40 {
        let pose = SonarWorld::random_free_pose(&map, &cfg, 0.0, &mut rng).unwrap();
        let w = SonarWorld::new(map.clone(), cfg.clone(), pose, 1).unwrap();
        let fast = w.reading_at(pose).ranges_px;
        let (x, y) = (pose.x_m / RES, pose.y_m / RES);
        for k in 0..6 {
            let a = pose.theta + SONAR_ANGLES_DEG[k].to_radians();
            let mut best = max_px;
            for j in 0..map.height() as i64 {
                for i in 0..map.width() as i64 {
                    if !map.is_wall(i, j) {
                        continue;
                    }
                    let (vx, vy) = (i as f64 + 0.5 - x, j as f64 + 0.5 - y);
                    let d = (vx * vx + vy * vy).sqrt();
                    if d <= best && vx * a.cos() + vy * a.sin() >= d * 15f64.to_radians().cos() - 1e-12 {
                        best = d;
                    }
                }
            }
            assert!((fast[k] - best).abs() < 1e-9, "pose {pose:?} sonar {k}: {} vs brute {}", fast[k], best);
        }
    }
}

#[test]
fn driving_into_a_wall_is_a_collision_and_never_an_overlap() {
    let mut m = MapBuilder::new("wall", 10.0, 10.0).border(0.05).build();
    for j in 0..200 {
        m.set_wall(120, j, true);
    }
    let mut w = world(m, WorldConfig::default(), 60.5, 100.5, 0.0);
    let mut first = None;
    for t in 0..400 {
        let o = w.step([1.0, 0.0]).unwrap();
        // Never overlapping: the disc's edge stays at or beyond the wall square.
        assert!(o.pose.x_m + 0.2 <= 120.0 * RES + 1e-9, "overlap at step {t}: x = {}", o.pose.x_m);
        if o.collided && first.is_none() {
            first = Some(t);
        }
    }
    let first = first.expect("the robot must hit the wall");
    // 60.5 → 116 px is 55.5 px = 2.775 m at 0.03 m per step: about step 92.
    assert!((85..100).contains(&first), "first collision at step {first}");
    assert!(w.collisions() > 250, "blocked steps counted: {}", w.collisions());
    // Within a quarter pixel of contact.
    assert!(w.pose().x_m > (120.0 - 4.0 - 0.26) * RES);
}

#[test]
fn a_fast_robot_does_not_tunnel_through_a_one_pixel_wall() {
    let mut m = MapBuilder::new("thin", 10.0, 10.0).border(0.05).build();
    for j in 0..200 {
        m.set_wall(100, j, true);
    }
    let mut cfg = WorldConfig::default();
    cfg.robot.max_speed_m_s = 50.0; // 5 m (100 px) per step
    let mut w = world(m, cfg, 80.5, 100.5, 0.0);
    for _ in 0..20 {
        let o = w.step([1.0, 0.0]).unwrap();
        assert!(o.pose.x_m < 100.0 * RES, "tunnelled to x = {} m", o.pose.x_m);
    }
    assert!(w.collisions() >= 19);
}

#[test]
fn collision_check_is_exact_for_the_disc() {
    let m = open_map(&[(100, 100)]);
    let cfg = WorldConfig::default(); // radius 4 px
    let w = world(m, cfg, 50.5, 50.5, 0.0);
    // The square [100, 101]²: a disc centred at (96.01, 100.5) is 3.99 px from it: overlap.
    assert!(w.collides_at(96.01 * RES, 100.5 * RES));
    assert!(!w.collides_at(95.99 * RES, 100.5 * RES));
    // Diagonal: centre at distance 4 from the corner (100, 100) along (−1, −1)/√2.
    let d = 4.0 / 2f64.sqrt();
    assert!(!w.collides_at((100.0 - d - 0.01) * RES, (100.0 - d - 0.01) * RES));
    assert!(w.collides_at((100.0 - d + 0.01) * RES, (100.0 - d + 0.01) * RES));
}

#[test]
fn start_in_a_wall_and_bad_commands_are_errors() {
    let m = builtin::train_room();
    let e = SonarWorld::new(m.clone(), WorldConfig::default(), Pose { x_m: 0.05, y_m: 0.05, theta: 0.0 }, 1);
    assert!(matches!(e, Err(WorldError::StartInWall { .. })), "{e:?}");
    let mut rng = Rng::new(3);
    let p = SonarWorld::random_free_pose(&m, &WorldConfig::default(), 0.1, &mut rng).unwrap();
    let mut w = SonarWorld::new(m, WorldConfig::default(), p, 1).unwrap();
    assert!(w.clearance_m() >= 0.1 - 1e-9);
    assert!(matches!(w.step([f64::NAN, 0.0]), Err(WorldError::BadCommand(..))));
    let mut bad = WorldConfig::default();
    bad.robot.radius_m = 0.01; // below a pixel
    assert!(matches!(SonarWorld::new(builtin::train_room(), bad, p, 1), Err(WorldError::Config(_))));
}

#[test]
fn pool_is_a_6_m_circle_and_the_vehicle_coasts() {
    let m = builtin::pool();
    let c = m.width() as f64 * RES / 2.0;
    // Pixel centres at radius < 3 m are free, beyond are wall.
    let free_r = (m.free_count() as f64 * RES * RES / std::f64::consts::PI).sqrt();
    assert!((free_r - 3.0).abs() < 0.02, "equivalent radius {free_r}");
    let mut cfg = WorldConfig::pool();
    cfg.sonar.max_range_m = 4.0;
    let mut w = SonarWorld::new(m, cfg, Pose { x_m: c, y_m: c, theta: 0.0 }, 1).unwrap();
    let r = w.reading_at(w.pose());
    for k in 0..6 {
        assert!((r.ranges_m[k] - 3.0).abs() < 0.05, "reading {k} at the centre: {}", r.ranges_m[k]);
    }
    // Inertia: speed builds up over several steps, then decays over several after the stop.
    let o1 = w.step([1.0, 0.0]).unwrap();
    assert!(o1.v_m_s > 0.0 && o1.v_m_s < 0.3 * 0.5, "first-step speed {}", o1.v_m_s);
    for _ in 0..30 {
        w.step([1.0, 0.0]).unwrap();
    }
    let cruising = w.step([1.0, 0.0]).unwrap().v_m_s;
    assert!((cruising - 0.3).abs() < 0.02, "cruise {cruising}");
    let coast = w.step([0.0, 0.0]).unwrap();
    assert!(coast.v_m_s > 0.1 && coast.moved_m > 0.0, "coasting speed {}", coast.v_m_s);
}

#[test]
fn noise_is_seeded_and_bounded() {
    let m = builtin::train_room();
    let mut cfg = WorldConfig::default();
    cfg.sonar.noise_sd_m = 0.05;
    let p = Pose { x_m: 5.0, y_m: 1.0, theta: 0.3 };
    let mut a = SonarWorld::new(m.clone(), cfg.clone(), p, 9).unwrap();
    let mut b = SonarWorld::new(m.clone(), cfg.clone(), p, 9).unwrap();
    let mut c = SonarWorld::new(m, cfg, p, 10).unwrap();
    let (ra, rb, rc) = (a.reading(), b.reading(), c.reading());
    assert_eq!(ra, rb);
    assert_ne!(ra, rc);
    let exact = a.reading_at(p);
    for k in 0..6 {
        assert!(ra.ranges_m[k] >= 0.0 && ra.ranges_m[k] <= 3.0);
        assert!((ra.ranges_m[k] - exact.ranges_m[k]).abs() < 0.3);
    }
}

#[test]
fn built_in_training_and_test_maps_differ_and_have_room() {
    let train = builtin::training_maps();
    let test = builtin::test_maps();
    assert_eq!(train.len(), 3);
    assert_eq!(test.len(), 3);
    for t in &test {
        assert!(train.iter().all(|m| m.walls() != t.walls()), "test map {} is a training map", t.name);
    }
    let cfg = WorldConfig::default();
    let mut rng = Rng::new(1);
    for m in train.iter().chain(test.iter()) {
        assert!(SonarWorld::random_free_pose(m, &cfg, 0.2, &mut rng).is_ok(), "{}", m.name);
        assert_eq!(builtin::by_name(&m.name).as_ref(), Some(m));
    }
}
