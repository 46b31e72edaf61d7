//! Map files: PNG, PGM (P2/P5) + ROS YAML, conventions, and bad input.

use biomim_sim_sonar::builtin::{self, MapBuilder};
use biomim_sim_sonar::map::parse_pgm;
use biomim_sim_sonar::*;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("biomim-sonar-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn png_round_trip_in_the_paper_convention() {
    let m = builtin::train_two_rooms();
    let p = tmp("two_rooms.png");
    m.write_png(&p).unwrap();
    let back = PixelMap::load_png(&p, PixelConvention::PAPER).unwrap();
    assert_eq!(back.walls(), m.walls());
    assert_eq!((back.width(), back.height()), (m.width(), m.height()));
    // The same image read with the ROS convention (white free) is the inverse map.
    let inv = PixelMap::load_png(&p, PixelConvention { free_is_dark: false, resolution_m: 0.05 }).unwrap();
    assert!(inv.walls().iter().zip(m.walls()).all(|(a, b)| a != b));
}

#[test]
fn ros_pgm_yaml_round_trip_and_origin() {
    let m = builtin::test_office();
    let y = tmp("office.yaml");
    m.write_ros(&y).unwrap();
    let back = PixelMap::load_ros_yaml(&y).unwrap();
    assert_eq!(back.walls(), m.walls());
    assert_eq!(back.resolution_m(), 0.05);
    // Hand-written YAML with an origin and comments.
    std::fs::write(&y, "# a map\nimage: office.pgm\nresolution: 0.05\norigin: [-1.5, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196  # default\nmode: trinary\n")
        .unwrap();
    let back = PixelMap::load_ros_yaml(&y).unwrap();
    assert_eq!(back.origin(), [-1.5, 2.0, 0.0]);
    assert_eq!(back.walls(), m.walls());
}

#[test]
fn ros_negate_reads_the_papers_black_free_maps() {
    // Paper-convention PNG (free black) with `negate: 1` is the same map.
    let m = builtin::train_room();
    let png = tmp("paper_room.png");
    m.write_png(&png).unwrap();
    let y = tmp("paper_room.yaml");
    std::fs::write(&y, "image: paper_room.png\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 1\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let back = PixelMap::load_ros_yaml(&y).unwrap();
    assert_eq!(back.walls(), m.walls());
}

#[test]
fn pgm_p2_and_p5_agree_and_thresholds_apply() {
    // 3×2 image, top row: 0 100 254, bottom row: 205 254 0 (maxval 254).
    let p2 = b"P2\n# comment\n3 2\n254\n0 100 254\n205 254 0\n";
    let mut p5 = b"P5 3 2 254\n".to_vec();
    p5.extend_from_slice(&[0, 100, 254, 205, 254, 0]);
    let a = parse_pgm(p2).unwrap();
    let b = parse_pgm(&p5).unwrap();
    assert_eq!(a, b);
    assert_eq!((a.0, a.1), (3, 2));
    assert!((a.2[2] - 255.0).abs() < 1e-9);
    // Through the YAML: with negate 0, p = (255 − v)/255; free if p < 0.196, i.e. v > 205.02.
    let pgm = tmp("tiny.pgm");
    std::fs::write(&pgm, p2).unwrap();
    let y = tmp("tiny.yaml");
    std::fs::write(&y, "image: tiny.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let m = PixelMap::load_ros_yaml(&y).unwrap();
    // Row 0 of the map is the image's bottom row: 205 (≈205.8 after scaling 255/254, free), 254→255 free, 0 wall.
    assert!(!m.is_wall(0, 0) && !m.is_wall(1, 0) && m.is_wall(2, 0));
    // Top row: 0 wall, 100 unknown → wall, 255 free.
    assert!(m.is_wall(0, 1) && m.is_wall(1, 1) && !m.is_wall(2, 1));
}

#[test]
fn missing_and_corrupt_files_are_clear_errors() {
    let e = PixelMap::load_png(&tmp("does-not-exist.png"), PixelConvention::PAPER).unwrap_err();
    assert!(matches!(e, MapError::Io { .. }), "{e}");
    assert!(e.to_string().contains("does-not-exist.png"));
    let bad = tmp("corrupt.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
    let e = PixelMap::load_png(&bad, PixelConvention::PAPER).unwrap_err();
    assert!(matches!(e, MapError::Png { .. }), "{e}");
    let e = parse_pgm(b"P5 4 4 255\n\x00\x01").unwrap_err();
    assert!(e.contains("raster"), "{e}");
    assert!(parse_pgm(b"P6 1 1 255\n\x00\x00\x00").unwrap_err().contains("magic"));
    assert!(parse_pgm(b"P2 2 1 255\n1 300").unwrap_err().contains("exceeds"));
    assert!(parse_pgm(b"P2 2").is_err());
}

#[test]
fn yaml_with_a_wrong_field_is_an_error_naming_it() {
    let path = tmp("wrong.yaml");
    let good = "image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
    assert!(RosMapYaml::parse(&path, good).is_ok());
    let cases = [
        (good.replace("resolution: 0.05", "resolution: fine"), "resolution"),
        (good.replace("negate: 0", "negate: 2"), "negate"),
        (good.replace("origin: [0, 0, 0]", "origin: [0, 0]"), "origin"),
        (format!("{good}colour: blue\n"), "colour"),
        (good.replace("image: x.pgm\n", ""), "image"),
        (good.replace("free_thresh: 0.196", "free_thresh: 0.9"), "free_thresh"),
        (good.replace("resolution: 0.05", "resolution: -1"), "resolution"),
        (format!("{good}just text\n"), "key: value"),
    ];
    for (text, what) in cases {
        let e = RosMapYaml::parse(&path, &text).unwrap_err().to_string();
        assert!(e.contains(what), "error `{e}` should name `{what}`");
    }
    // Through the loader, the YAML error comes before any image read.
    std::fs::write(&path, good.replace("negate: 0", "negate: maybe")).unwrap();
    let e = PixelMap::load_ros_yaml(&path).unwrap_err();
    assert!(matches!(e, MapError::Yaml { line: 4, .. }), "{e}");
    // A YAML naming a missing image.
    std::fs::write(&path, good).unwrap();
    assert!(matches!(PixelMap::load_ros_yaml(&path).unwrap_err(), MapError::Io { .. }));
}

#[test]
fn a_map_with_no_free_space_is_rejected() {
    let e = PixelMap::from_walls("solid", 10, 10, 0.05, vec![true; 100]).unwrap_err();
    assert!(matches!(e, MapError::NoFreeSpace { .. }), "{e}");
    // Also through a file: an all-light image in the paper's convention.
    let m = MapBuilder::new("x", 1.0, 1.0).build();
    let p = tmp("solid.png");
    let mut rgb = vec![255u8; m.width() * m.height() * 3];
    rgb[0] = 255;
    map::write_rgb_png(&p, m.width(), m.height(), &rgb).unwrap();
    let e = PixelMap::load_png(&p, PixelConvention::PAPER).unwrap_err();
    assert!(matches!(e, MapError::NoFreeSpace { .. }), "{e}");
    assert!(PixelMap::from_walls("bad", 3, 3, 0.05, vec![false; 8]).is_err());
    assert!(PixelMap::from_walls("bad", 3, 3, 0.0, vec![false; 9]).is_err());
}
