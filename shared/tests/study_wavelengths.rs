//! Studies answered in wavelengths (docs/statistics.md §1.1, §1.2): spatial bands counted
//! against the grid, the temporal and spatial formulations agreeing where their grids coincide,
//! both units and the modes in every band, band scans, road-class variants, and the band sets
//! and variants refused with the field to change.

use serde_json::{json, Value};
use std::f64::consts::PI;
use std::ops::ControlFlow;
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::{Study, StudyResults};

/// A 40 m bridge with `f_1 = pi / (2 L^2) sqrt(EI / m)` = 2.9993 Hz (EI = 1.12e11 N m², m =
/// 12 000 kg/m), three modes, under one moving force (which does not feel the road).
fn scenario(road: Value) -> Value {
    json!({"bridge": {"span": 40.0, "mass_per_length": 12000.0, "flexural_rigidity": 1.12e11,
                      "damping_ratio": 0.02, "modes": 3},
           "vehicle": {"kind": "moving_forces", "axles": [{"load": 100000.0, "offset": 0.0}]},
           "road": road, "solver": {"time_step": 0.002}})
}

/// `def` with a damped sprung mass (2.65 Hz) instead of the moving force, so the road matters.
fn sprung(mut def: Value) -> Value {
    def["model"]["scenario"]["vehicle"] =
        json!({"kind": "sprung_mass", "mass": 5750.0, "stiffness": 1595000.0, "damping": 5000.0});
    def
}

/// Spatial grid `n_m = 0.01 m` cycles/m, m = 1..200: wavelengths `100 / m` m.
fn spatial_road() -> Value {
    json!({"class": "A", "formulation": "spatial", "spatial_frequency_min": 0.01,
           "spatial_frequency_max": 2.01, "frequencies": 200})
}

fn definition(road: Value, speed: (f64, f64), bands: Value) -> Value {
    json!({"name": "waves", "model": {"kind": "vbi", "scenario": scenario(road),
        "speed": {"min": speed.0, "max": speed.1}, "bands": bands},
        "samples": 8, "phase_sets": 1, "seed": 5, "resamples": 20})
}

fn study(def: &Value) -> Study {
    Study::from_value(def).unwrap_or_else(|e| panic!("{e}"))
}

/// Every batch of `s` in plan order (or reversed), `rows` base rows each.
fn run(s: &Study, rows: u32, reverse: bool) -> Vec<BatchOutput> {
    let mut plan = s.plan(rows);
    if reverse {
        plan.reverse();
    }
    plan.iter()
        .map(|b| {
            s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect()
}

fn results(s: &Study) -> StudyResults {
    s.aggregate(&run(s, 3, false)).unwrap()
}

fn fields(def: &Value) -> Vec<String> {
    Study::from_value(def)
        .err()
        .unwrap_or_else(|| panic!("accepted: {def}"))
        .errors
        .into_iter()
        .map(|e| e.field)
        .collect()
}

#[test]
fn spatial_bands_group_exactly_the_harmonics_they_name() {
    // Wavelength [a, b) holds harmonic m when 100 / m lies in it: m in (100 / b, 100 / a],
    // floor(100 / a) - floor(100 / b) of them; cycles/m [c, d) holds m in [100 c, 100 d).
    let bands = json!([
        {"name": "2-4 m", "min_wavelength_m": 2.001, "max_wavelength_m": 4.001},
        {"name": "4-8 m", "min_wavelength_m": 4.001, "max_wavelength_m": 8.001},
        {"name": "1-2 m", "min_wavelength_m": 0.995, "max_wavelength_m": 1.98}]);
    let s = study(&definition(spatial_road(), (10.0, 20.0), bands));
    assert_eq!(
        s.group_names(),
        ["speed", "2-4 m", "4-8 m", "1-2 m", "rest"]
    );
    let groups = s.salib_problem().groups.unwrap();
    let count = |name: &str| groups.iter().filter(|g| *g == name).count();
    let expected = [
        (100.0f64 / 2.001).floor() - (100.0f64 / 4.001).floor(),
        (100.0f64 / 4.001).floor() - (100.0f64 / 8.001).floor(),
        (100.0f64 / 0.995).floor() - (100.0f64 / 1.98).floor(),
    ];
    assert_eq!(expected, [25.0, 12.0, 50.0]);
    assert_eq!(
        [
            count("2-4 m"),
            count("4-8 m"),
            count("1-2 m"),
            count("rest")
        ],
        [25, 12, 50, 200 - 25 - 12 - 50]
    );
    // Harmonics 25..49 (n = 0.25 .. 0.49) are U_24 .. U_48, inputs in order.
    let problem = s.salib_problem();
    let members: Vec<&str> = problem
        .names
        .iter()
        .zip(&groups)
        .filter(|(_, g)| *g == "2-4 m")
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(members.first(), Some(&"U_24"));
    assert_eq!(members.last(), Some(&"U_48"));

    // Both units: cells [0.25, 0.50) cycles/m are wavelengths (2, 4] m, [2.5, 5) Hz at 10 m/s
    // and [5, 10) Hz at 20 m/s; f_1 = 2.9993 Hz is inside at 10 m/s only, and the 4-8 m band
    // ([1.3, 2.5) then [2.6, 5) Hz) takes it over at 20 m/s.
    let r = results(&s);
    let f1 = PI / (2.0 * 40.0f64.powi(2)) * (1.12e11f64 / 12000.0).sqrt();
    let c = r.groups[1].coverage.as_ref().unwrap();
    let near = |a: f64, b: f64| (a - b).abs() < 1e-9 * b.abs().max(1.0);
    assert!(
        near(c.min_wavelength_m, 2.0) && near(c.max_wavelength_m, 4.0),
        "{c:?}"
    );
    assert!(
        near(c.slowest.min_hz, 2.5) && near(c.slowest.max_hz, 5.0),
        "{c:?}"
    );
    assert!(
        near(c.fastest.min_hz, 5.0) && near(c.fastest.max_hz, 10.0),
        "{c:?}"
    );
    assert!(near(c.min_hz, 2.5) && near(c.max_hz, 10.0));
    assert_eq!(c.slowest.modes.len(), 1);
    assert_eq!(c.slowest.modes[0].body, "bridge");
    assert_eq!(c.slowest.modes[0].mode, 1);
    assert!((c.slowest.modes[0].frequency_hz - f1).abs() < 1e-6 * f1);
    assert!(c.fastest.modes.is_empty());
    let c = r.groups[2].coverage.as_ref().unwrap();
    assert!(c.slowest.modes.is_empty());
    assert_eq!(c.fastest.modes.len(), 1);
    assert_eq!(r.groups[2].min_wavelength_m, Some(4.001));
    assert!(r.groups[0].coverage.is_none(), "speed has no wavelengths");
    assert!(r.groups[4].coverage.is_some(), "rest is described too");
}

#[test]
fn temporal_and_spatial_bands_agree_where_the_grids_coincide() {
    // At one speed v the temporal grid omega_k = 2 pi v n_k is the spatial grid n_k, the
    // amplitudes agree (S_FF(omega) d omega = G_d(n) dn), and Hz band [f1, f2) is cycles/m band
    // [f1 / v, f2 / v): the two studies differ by rounding only.
    let v = 20.0;
    let w = 2.0 * PI * v;
    let temporal = json!({"class": "B", "omega_min": 0.02 * w, "omega_max": 1.02 * w,
                          "frequencies": 100});
    let spatial = json!({"class": "B", "formulation": "spatial", "spatial_frequency_min": 0.02,
                         "spatial_frequency_max": 1.02, "frequencies": 100});
    let hz = json!([{"name": "low", "min_hz": 2.1, "max_hz": 6.1},
                    {"name": "mid", "min_hz": 6.1, "max_hz": 12.1}]);
    let cpm = json!([{"name": "low", "min_cycles_per_m": 0.105, "max_cycles_per_m": 0.305},
                     {"name": "mid", "min_cycles_per_m": 0.305, "max_cycles_per_m": 0.605}]);
    let t = study(&sprung(definition(temporal, (v, v), hz)));
    let s = study(&sprung(definition(spatial, (v, v), cpm)));
    assert_eq!(t.group_names(), s.group_names());
    assert_eq!(t.salib_problem().groups, s.salib_problem().groups);
    let (rt, rs) = (results(&t), results(&s));
    assert_eq!(rt.groups[1].inputs, 20);
    assert_eq!(rt.groups[2].inputs, 30);
    for (name, ot) in &rt.outputs {
        let os = &rs.outputs[name];
        for (gt, gs) in ot
            .mean_of_ratios
            .groups
            .iter()
            .zip(&os.mean_of_ratios.groups)
        {
            assert!(
                (gt.S1 - gs.S1).abs() < 1e-7,
                "{name} {}: {gt:?} {gs:?}",
                gt.name
            );
            assert!(
                (gt.ST - gs.ST).abs() < 1e-7,
                "{name} {}: {gt:?} {gs:?}",
                gt.name
            );
        }
        // One speed: the speed explains nothing, exactly.
        assert_eq!(ot.mean_of_ratios.groups[0].ST, 0.0);
        assert!(ot.mean_of_ratios.groups[1].ST > 0.01, "{name}: {ot:?}");
    }
    // The same band in both units: the temporal band reads as wavelengths v / f.
    let (ct, cs) = (
        rt.groups[1].coverage.as_ref().unwrap(),
        rs.groups[1].coverage.as_ref().unwrap(),
    );
    for (a, b) in [
        (ct.min_hz, cs.min_hz),
        (ct.max_hz, cs.max_hz),
        (ct.min_wavelength_m, cs.min_wavelength_m),
        (ct.max_wavelength_m, cs.max_wavelength_m),
    ] {
        assert!((a - b).abs() < 1e-9 * b, "{ct:?} {cs:?}");
    }
}

#[test]
fn a_scan_ranks_its_bands_and_variants_equal_their_own_studies() {
    // n = 0.005 .. 2 cycles/m (wavelengths 200 .. 0.5 m); octaves 0.5 .. 100 m.
    let road = json!({"class": "A", "formulation": "spatial", "spatial_frequency_min": 0.005,
                      "spatial_frequency_max": 2.005, "frequencies": 400});
    let scan = json!({"scan": {"unit": "wavelength", "min": 0.5, "max": 100.0}});
    let mut def = sprung(definition(road, (10.0, 20.0), scan));
    def["samples"] = json!(4);
    def["model"]["variants"] = json!({"road.class": ["A", "C"]});
    let s = study(&def);
    assert_eq!(s.group_names().len(), 1 + 8 + 1);
    assert_eq!(s.group_names()[8], "64-100 m");
    let plan = s.plan(3);
    assert_eq!(
        plan.iter().map(|b| b.phase_set).max(),
        Some(1),
        "two variants of one phase set"
    );
    let outputs = run(&s, 3, false);
    let r = s.aggregate(&outputs).unwrap();
    let again = s.aggregate(&run(&s, 1, true)).unwrap();
    assert_eq!(
        serde_json::to_string(&r).unwrap(),
        serde_json::to_string(&again).unwrap(),
        "any batch split, any order"
    );
    let variants = r.variants.as_ref().unwrap();
    assert_eq!(variants.len(), 2);
    assert_eq!(r.phase_sets_complete, [0, 1]);
    for (v, class) in variants.iter().zip(["A", "C"]) {
        assert_eq!(v.field, "road.class");
        assert_eq!(v.value, json!(class));
        // The variant is the study of that class alone.
        let mut alone = def.clone();
        alone["model"].as_object_mut().unwrap().remove("variants");
        alone["model"]["scenario"]["road"]["class"] = json!(class);
        let a = study(&alone);
        let ra = a.aggregate(&run(&a, 2, false)).unwrap();
        assert_eq!(
            serde_json::to_string(&ra).unwrap(),
            serde_json::to_string(&v.results).unwrap()
        );
        for out in v.results.outputs.values() {
            let ranking = out.ranking.as_ref().unwrap();
            assert_eq!(ranking.len(), 8);
            assert!(ranking.windows(2).all(|w| w[0].ST >= w[1].ST));
            assert_eq!(ranking[0].rank, 1);
            let table = &out.mean_of_ratios.groups;
            let top = table.iter().find(|g| g.name == ranking[0].name).unwrap();
            assert_eq!(top.ST, ranking[0].ST);
        }
    }
    // A rougher road changes the runs' outputs (the classes differ by a factor of 4 in G_d).
    assert_ne!(
        variants[0].results.outputs["dif_displacement"].per_phase_set[0].std,
        variants[1].results.outputs["dif_displacement"].per_phase_set[0].std
    );
    // The SALib export numbers the variants' phase sets as the plan does.
    let export = s.salib_export(&outputs).unwrap();
    let sets: Vec<u32> = export.phase_sets.iter().map(|p| p.phase_set).collect();
    assert_eq!(sets, [0, 1]);
    assert_eq!(s.plan_phase_sets(), 2);
}

#[test]
fn bad_band_sets_and_variants_are_refused_with_their_fields() {
    let spatial = |bands: Value| definition(spatial_road(), (10.0, 20.0), bands);
    let wl = |name: &str, a: f64, b: f64| json!({"name": name, "min_wavelength_m": a, "max_wavelength_m": b});
    // Overlapping.
    let f = fields(&spatial(json!([wl("a", 2.0, 4.0), wl("b", 3.0, 8.0)])));
    assert_eq!(f, ["model.bands[1]"]);
    // Outside the grid (wavelengths 0.5 .. 100 m): empty.
    let f = fields(&spatial(json!([
        wl("a", 2.0, 4.0),
        wl("far", 200.0, 400.0)
    ])));
    assert_eq!(f, ["model.bands[1]"]);
    // Hz on a spatial grid, and wavelengths on a temporal one.
    let f = fields(&spatial(
        json!([{"name": "a", "min_hz": 1.0, "max_hz": 2.0}]),
    ));
    assert_eq!(f, ["model.bands[0]"]);
    let temporal = json!({"class": "A", "omega_min": 1.74, "omega_max": 75.54,
                          "frequencies": 100});
    let f = fields(&definition(
        temporal,
        (10.0, 20.0),
        json!([wl("a", 2.0, 4.0)]),
    ));
    assert_eq!(f, ["model.bands[0]"]);
    // No edges, reversed edges, two units at once.
    let f = fields(&spatial(json!([{"name": "a"}, wl("b", 4.0, 2.0),
        {"name": "c", "min_wavelength_m": 1.0, "max_wavelength_m": 2.0,
         "min_cycles_per_m": 0.1, "max_cycles_per_m": 0.2}])));
    assert_eq!(
        f,
        [
            "model.bands[0]",
            "model.bands[1].max_wavelength_m",
            "model.bands[2]"
        ]
    );
    // Too many bands.
    let many: Vec<Value> = (0..65)
        .map(|i| wl(&format!("b{i}"), 1.0 + f64::from(i), 1.5 + f64::from(i)))
        .collect();
    assert_eq!(fields(&spatial(json!(many))), ["model.bands"]);
    // A scan too fine, and one whose longest octave the grid does not reach.
    let scan = |min: f64, max: f64, p: u32| json!({"scan": {"unit": "wavelength", "min": min, "max": max, "per_octave": p}});
    assert_eq!(
        fields(&spatial(scan(0.5, 100.0, 12))),
        ["model.bands.scan.per_octave"]
    );
    // 128-256 and 256-400 m hold no harmonic of a grid whose longest wavelength is 100 m.
    assert_eq!(
        fields(&spatial(scan(0.5, 400.0, 1))),
        ["model.bands.scan", "model.bands.scan"]
    );
    assert_eq!(
        fields(&spatial(
            json!({"scan": {"unit": "metres", "min": 1, "max": 2}})
        )),
        ["model.bands.scan.unit"]
    );
    // Variants: too many, a bad value, a field that cannot vary, two fields.
    let with = |variants: Value| {
        let mut d = spatial(json!([wl("a", 2.0, 4.0)]));
        d["model"]["variants"] = variants;
        d
    };
    assert_eq!(
        fields(&with(
            json!({"road.class": ["A", "B", "C", "D", "E", "F", "G", "H", "A"]})
        )),
        ["model.variants.road.class"]
    );
    assert_eq!(
        fields(&with(json!({"road.class": ["A", "Z", "A"]}))),
        [
            "model.variants.road.class[1]",
            "model.variants.road.class[2]"
        ]
    );
    assert_eq!(
        fields(&with(json!({"vehicle.preset": ["paper_table2"]}))),
        ["model.variants.vehicle.preset"]
    );
    assert_eq!(
        fields(&with(json!({"road.class": ["A"], "road.gd_n0": [1e-6]}))),
        ["model.variants"]
    );
}
