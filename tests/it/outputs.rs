//! Outputs: the pictures are real SVG and PNG files with their axes and legends, and the
//! PwHopper wall group expands into the walls its parameters describe.

use hopper_dem::output::plot::{self, Chart, Series};
use hopper_dem::scene::schema::WallSpec;

#[test]
fn charts_render_to_svg_and_png() {
    let chart = Chart {
        title: "t".into(),
        x_label: "discharged mass fraction (-)".into(),
        y_label: "class mass fraction (-)".into(),
        series: vec![
            Series {
                label: "fine".into(),
                x: vec![0.0, 0.5, 1.0],
                y: vec![0.6, 0.5, 0.3],
                dashed: false,
                color: None,
                band: Some(vec![(0.5, 0.7), (0.45, 0.55), (0.2, 0.4)]),
            },
            Series {
                label: "fine feed".into(),
                x: vec![0.0, 1.0],
                y: vec![0.5, 0.5],
                dashed: true,
                color: None,
                band: None,
            },
        ],
        y_range: Some((0.0, 1.0)),
    };
    let svg = plot::svg(&chart);
    for text in ["discharged mass fraction (-)", "class mass fraction (-)", "fine feed", "<polyline"] {
        assert!(svg.contains(text), "svg lacks {text}");
    }
    // The band is one shaded polygon: three upper points out, three lower points back.
    assert_eq!(svg.matches("<polygon").count(), 1);
    let poly = svg.split("<polygon points=\"").nth(1).unwrap().split('"').next().unwrap();
    assert_eq!(poly.split(' ').count(), 6, "{poly}");
    let png = plot::png(&svg).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A picture with text and lines compresses to far more than a blank canvas.
    let blank = plot::png(&plot::svg(&Chart::default())).unwrap();
    assert!(png.len() > blank.len() + 2000, "{} vs blank {}", png.len(), blank.len());
}

#[test]
fn pw_hopper_expands_to_cylinder_cone_and_gate() {
    let g = WallSpec::PwHopper {
        name: "h".into(),
        material: "glass".into(),
        gate_material: "steel".into(),
        diameter: 0.18,
        cylinder_height: 0.12,
        cone_half_angle_deg: 40.0,
        outlet_diameter: 0.08,
        z_outlet: 0.0,
    };
    let walls = g.expand();
    let names: Vec<&str> = walls.iter().map(|w| w.name()).collect();
    assert_eq!(names, ["h.bin", "h.cone", "h.gate"]);
    let WallSpec::Cone { z_top, r_top, r_bottom, .. } = &walls[1] else { panic!("{:?}", walls[1]) };
    // (0.09 - 0.04) / tan 40° = 0.059588 m
    assert!((z_top - 0.05 / 40f64.to_radians().tan()).abs() < 1e-12 && *r_top == 0.09 && *r_bottom == 0.04);
    let WallSpec::Cylinder { z_min, z_max, .. } = &walls[0] else { panic!() };
    assert!((z_min - z_top).abs() < 1e-15 && (z_max - z_top - 0.12).abs() < 1e-15);
    assert_eq!(walls[2].material(), "steel");
}
