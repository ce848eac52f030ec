use super::*;

fn set(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn every_case_file_parses_and_validates() {
    for (file, text) in [
        ("dam_break_wet_bed.toml", DAM_BREAK_WET_BED),
        ("hydrostatic_2d.toml", HYDROSTATIC_2D),
        ("hydrostatic_3d.toml", HYDROSTATIC_3D),
        ("film_inclined_plane.toml", FILM_INCLINED_PLANE),
        ("poiseuille.toml", POISEUILLE),
        ("couette.toml", COUETTE),
    ] {
        let case = Case::from_toml_str(text).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(format!("{}.toml", case.name), file);
    }
}

#[test]
fn empty_file_is_the_papers_dam_break() {
    // The shipped case differs from the schema's (the paper's) defaults only in the
    // artificial viscosity and the Courant number, which its comments explain.
    let empty = Case::from_toml_str("").unwrap();
    let mut shipped = Case::default_dam_break();
    assert_eq!(shipped.artificial_viscosity.alpha, 0.1);
    assert_eq!(shipped.time.cfl, 0.2);
    shipped.artificial_viscosity.alpha = 1.0;
    shipped.time.cfl = 0.25;
    assert_eq!(empty, shipped);
}

/// Every dotted key of `a` whose value differs in `b`, with `a`'s value.
fn differing_keys(a: &toml::Table, b: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (key, value) in a {
        let dotted = format!("{prefix}{key}");
        match (value, b.get(key)) {
            (toml::Value::Table(a), Some(toml::Value::Table(b))) => {
                differing_keys(a, b, &format!("{dotted}."), out)
            }
            (a, Some(b)) if a == b => {}
            (a, _) => out.push(format!("{dotted} ({a})")),
        }
    }
}

#[test]
fn the_shipped_file_names_every_key_it_sets_away_from_the_default() {
    let defaults = toml::Table::try_from(Case::from_toml_str("").unwrap()).unwrap();
    let shipped = toml::Table::try_from(Case::default_dam_break()).unwrap();
    let mut differ = Vec::new();
    differing_keys(&defaults, &shipped, "", &mut differ);
    // And nothing the shipped file sets that the defaults leave out.
    let mut other_way = Vec::new();
    differing_keys(&shipped, &defaults, "", &mut other_way);
    let key = |k: &String| k.split(' ').next().unwrap_or_default().to_owned();
    assert_eq!(
        other_way.iter().map(key).collect::<Vec<_>>(),
        differ.iter().map(key).collect::<Vec<_>>()
    );
    let header = DAM_BREAK_WET_BED
        .lines()
        .find_map(|l| l.strip_prefix("#   differ from the defaults: "))
        .expect("the header lists the keys that differ from the defaults");
    let listed: Vec<String> = header.split(", ").map(str::to_owned).collect();
    assert_eq!(listed, differ, "the header's list against the defaults");
}

#[test]
fn defaults_are_the_papers() {
    let case = Case::from_toml_str("").unwrap();
    assert_eq!(case.dimension, 2);
    assert_eq!(case.precision, Precision::F64);
    assert_eq!(case.kernel, KernelName::CubicSpline);
    assert_eq!(case.boundary, BoundaryName::Morris);
    assert_eq!(case.viscosity, ViscosityName::Tensor);
    assert_eq!(case.threads, 0);
    assert_eq!(case.simd, SimdName::Auto);
    let Geometry::DamBreak(g) = &case.geometry else {
        panic!("default geometry is a dam break");
    };
    assert_eq!(
        (g.tank_length, g.tank_height, g.tank_width),
        (1.5, 0.3, 0.1)
    );
    assert_eq!(
        (
            g.reservoir_length,
            g.reservoir_depth,
            g.layer_depth,
            g.gate_speed
        ),
        (0.38, 0.15, 0.018, 1.5)
    );
    assert_eq!(case.resolution.preset, Preset::Medium);
    assert_eq!(case.resolution.particles_per_depth, None);
    assert_eq!(case.resolution.smoothing_ratio, 1.3);
    assert_eq!(
        (case.fluid.density, case.fluid.viscosity, case.fluid.gravity),
        (1000.0, 3.2e-3, 9.81)
    );
    assert_eq!(case.eos.gamma, 7.0);
    assert_eq!(case.eos.stiffness, Stiffness::Depth);
    assert_eq!(case.eos.stiffness_factor, 200.0);
    let av = &case.artificial_viscosity;
    assert_eq!((av.alpha, av.beta, av.epsilon), (1.0, 1.0, 0.1));
    assert_eq!((case.walls.lj_factor, case.walls.beta_max), (5.0, 1.5));
    assert_eq!(
        (case.time.end, case.time.cfl, case.time.dt),
        (0.6, 0.25, None)
    );
    assert_eq!(case.output.frame_interval, 0.02);
    assert_eq!(
        case.output.snapshots,
        [0.156, 0.219, 0.281, 0.343, 0.406, 0.468, 0.531]
    );
    assert!(case.output.vtk && case.output.png);
    assert_eq!(case.reference_depth(), 0.15);
    assert_eq!(case.spacing(), 0.15 / 53.0);
    assert_eq!(case.smoothing_length(), 1.3 * (0.15 / 53.0));
}

#[test]
fn hydrostatic_kind_has_its_own_defaults() {
    let case = Case::from_toml_str("[geometry]\nkind = \"hydrostatic\"\n").unwrap();
    assert_eq!(
        case.geometry,
        Geometry::Hydrostatic(Hydrostatic {
            tank_length: 0.4,
            tank_height: 0.4,
            tank_width: 0.2,
            depth: 0.2,
        })
    );
    assert_eq!(case.name, "hydrostatic");
    assert_eq!(case.fluid.viscosity, 1e-3);
    assert_eq!(case.time.end, 1.0);
    assert!(case.output.snapshots.is_empty());
    assert_eq!(case.boundary, BoundaryName::Morris);
    assert_eq!(case.kernel, KernelName::CubicSpline);
    assert_eq!(case.reference_depth(), 0.2);
}

#[test]
fn hydrostatic_3d_is_small() {
    let case = Case::from_toml_str(HYDROSTATIC_3D).unwrap();
    assert_eq!(case.dimension, 3);
    assert_eq!(case.particles_per_depth(), 10);
    assert_eq!(case.spacing(), 0.005);
    assert_eq!(case.time.end, 0.25);
}

#[test]
fn presets_give_35_53_71() {
    for (preset, n) in [("coarse", 35), ("medium", 53), ("fine", 71)] {
        let text = format!("[resolution]\npreset = \"{preset}\"\n");
        assert_eq!(Case::from_toml_str(&text).unwrap().particles_per_depth(), n);
    }
    let text = "[resolution]\npreset = \"fine\"\nparticles_per_depth = 20\n";
    assert_eq!(Case::from_toml_str(text).unwrap().particles_per_depth(), 20);
}

#[test]
fn set_overrides_numbers_and_bare_strings() {
    let overrides = set(&[
        ("time.end", "0.1"),
        ("resolution.preset", "fine"),
        ("kernel", "\"wendland_c2\""),
        ("output.snapshots", "[0.05, 0.1]"),
        ("output.png", "false"),
        ("resolution.particles_per_depth", "40"),
        ("time.dt", "1e-5"),
    ]);
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &overrides).unwrap();
    assert_eq!(case.time.end, 0.1);
    assert_eq!(case.resolution.preset, Preset::Fine);
    assert_eq!(case.kernel, KernelName::WendlandC2);
    assert_eq!(case.output.snapshots, [0.05, 0.1]);
    assert!(!case.output.png);
    assert_eq!(case.particles_per_depth(), 40);
    assert_eq!(case.time.dt, Some(1e-5));
}

#[test]
fn set_preset_and_end() {
    let case = Case::from_toml_str_with_overrides(
        DAM_BREAK_WET_BED,
        &set(&[("resolution.preset", "fine")]),
    )
    .unwrap();
    assert_eq!(case.particles_per_depth(), 71);
    // The embedded file's snapshots reach 0.531 s: a shorter run drops those after
    // its end, unless the snapshots are set too.
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &set(&[("time.end", "0.3")]))
        .unwrap();
    assert_eq!(case.time.end, 0.3);
    assert_eq!(case.output.snapshots, [0.156, 0.219, 0.281]);
    let case = Case::from_toml_str_with_overrides(DAM_BREAK_WET_BED, &set(&[("time.end", "0.1")]))
        .unwrap();
    assert_eq!(case.time.end, 0.1);
    assert!(case.output.snapshots.is_empty());
    let err = Case::from_toml_str_with_overrides(
        DAM_BREAK_WET_BED,
        &set(&[("time.end", "0.1"), ("output.snapshots", "[0.2]")]),
    )
    .unwrap_err();
    assert_eq!(err.key(), Some("output.snapshots"));
    let case = Case::from_toml_str_with_overrides(
        DAM_BREAK_WET_BED,
        &set(&[("time.end", "0.1"), ("output.snapshots", "[]")]),
    )
    .unwrap();
    assert_eq!(case.time.end, 0.1);
}

#[test]
fn set_into_an_omitted_section_creates_it() {
    let case = Case::from_toml_str_with_overrides("", &set(&[("walls.beta_max", "2")])).unwrap();
    assert_eq!(case.walls.beta_max, 2.0);
}

#[test]
fn set_rejects_keys_outside_the_schema() {
    for key in [
        "time.stop",
        "nosuch",
        "nosuch.key",
        "time.end.x",
        "fluid",
        "geometry.foo",
    ] {
        let err = Case::from_toml_str_with_overrides("", &set(&[(key, "1")])).unwrap_err();
        assert!(err.to_string().contains(key), "{key}: {err}");
    }
    // A key of the other geometry kind passes the schema check, then fails its kind's.
    let err =
        Case::from_toml_str_with_overrides("", &set(&[("geometry.depth", "0.1")])).unwrap_err();
    assert!(
        matches!(err.without_origin(), CaseError::UnknownKey { key, .. } if key == "geometry.depth")
    );
}

#[test]
fn parse_set_splits_at_the_first_equals() {
    assert_eq!(
        parse_set("name=a=b").unwrap(),
        ("name".to_owned(), "a=b".to_owned())
    );
    assert!(parse_set("time.end").is_err());
    assert!(parse_set("=1").is_err());
}

#[test]
fn resolved_case_round_trips_through_toml_and_json() {
    for text in [
        DAM_BREAK_WET_BED,
        HYDROSTATIC_2D,
        HYDROSTATIC_3D,
        FILM_INCLINED_PLANE,
        POISEUILLE,
        COUETTE,
    ] {
        let case = Case::from_toml_str(text).unwrap();
        let again = Case::from_toml_str(&toml::to_string(&case).unwrap()).unwrap();
        assert_eq!(again, case);
        let json: Case = serde_json::from_str(&serde_json::to_string(&case).unwrap()).unwrap();
        assert_eq!(json, case);
    }
}

#[test]
fn names_round_trip() {
    fn check<N: Name + PartialEq + std::fmt::Debug>() {
        for &n in N::ALL {
            assert_eq!(N::from_name(n.as_str()), Some(n));
        }
        assert_eq!(N::from_name("no such name"), None);
    }
    check::<Precision>();
    check::<KernelName>();
    check::<BoundaryName>();
    check::<ViscosityName>();
    check::<GeometryKind>();
    check::<Preset>();
    check::<Stiffness>();
    check::<SimdName>();
    assert_eq!(
        KernelName::allowed(),
        "cubic_spline, wendland_c2, quintic_spline"
    );
}

#[test]
fn messages_name_the_key_and_the_rule() {
    let err = Case::from_toml_str("[fluid]\nviscosity = -1\n").unwrap_err();
    assert_eq!(err.to_string(), "fluid.viscosity: must be >= 0 (got -1)");
    let err = Case::from_toml_str("kernel = \"gaussian\"\n").unwrap_err();
    assert_eq!(
        err.to_string(),
        "kernel: unknown value \"gaussian\", allowed: cubic_spline, wendland_c2, quintic_spline"
    );
    assert_eq!(err.exit_code(), 2);
}

#[test]
fn the_local_acoustic_limit_is_refused_outside_its_range() {
    for bad in ["-0.5", "2.5"] {
        let err = Case::from_toml_str(&format!("[time]\nlocal_acoustic = {bad}\n")).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("time.local_acoustic: must be in (0, 2], or 0 for none"),
            "{err}"
        );
        assert_eq!(err.exit_code(), 2);
    }
    let case = Case::from_toml_str("[time]\nlocal_acoustic = 0.5\n").expect("0.5 is allowed");
    assert_eq!(case.time.local_acoustic, Some(0.5));
    assert_eq!(Case::from_toml_str("").unwrap().time.local_acoustic, None);
    // 0 is "none", so that `--set` can switch off a limit a case file sets.
    Case::from_toml_str("[time]\nlocal_acoustic = 0\n").expect("0 is allowed");
}

#[test]
fn missing_file_names_its_path() {
    let err = Case::from_file("/no/such/dir/case.toml").unwrap_err();
    assert!(matches!(err, CaseError::Io { .. }));
    assert!(err.to_string().contains("/no/such/dir/case.toml"), "{err}");
}

#[test]
fn shear_flows_refuse_gravity_and_bad_drivers() {
    let cases = [
        (FILM_INCLINED_PLANE, "fluid.gravity", "9.81"),
        (FILM_INCLINED_PLANE, "geometry.body_force", "-1e-4"),
        (POISEUILLE, "geometry.lid_speed", "-1.0"),
        (COUETTE, "eos.sound_speed", "0.0"),
        (COUETTE, "walls.lj_strength", "-1.0"),
    ];
    for (text, key, value) in cases {
        let err = Case::from_toml_str_with_overrides(text, &set(&[(key, value)])).unwrap_err();
        assert_eq!(err.key(), Some(key), "{key}={value}: {err}");
    }
    // A film key does not belong to a dam break.
    let err = Case::from_toml_str("[geometry]\nside = 1e-3\n").unwrap_err();
    assert!(matches!(err, CaseError::UnknownKey { .. }), "{err}");
}

#[test]
fn film_defaults_are_the_papers_set_up() {
    let case = Case::from_toml_str("[geometry]\nkind = \"film\"\n").unwrap();
    let Geometry::Film(g) = &case.geometry else {
        panic!("a film");
    };
    assert_eq!((g.side, g.body_force), (1e-3, 1e-4));
    assert_eq!(case.fluid.gravity, 0.0);
    assert_eq!(case.fluid.viscosity / case.fluid.density, 1e-6);
    assert_eq!(case.time.end, 4.0);
    assert_eq!(case.artificial_viscosity.alpha, 0.0);
    assert!(case.eos.sound_speed.is_some());
}

#[test]
fn an_empty_file_of_each_kind_is_its_defaults() {
    for &kind in GeometryKind::ALL {
        let text = format!("[geometry]\nkind = \"{kind}\"\n");
        if kind == GeometryKind::Tank {
            // A tank of the case's own holds no water until the case gives some.
            let err = Case::from_toml_str(&text).unwrap_err();
            assert!(err.to_string().contains("[[fluid_block]]"), "{err}");
            let block = "[[fluid_block]]\nname = \"w\"\nlo = [0.0, 0.0]\nhi = [0.5, 0.25]\n";
            let mut expected = Case::defaults(kind);
            expected.fluid_blocks = vec![super::FluidBlock {
                name: "w".into(),
                lo: vec![0.0, 0.0],
                hi: vec![0.5, 0.25],
            }];
            assert_eq!(
                Case::from_toml_str(&format!("{text}{block}")).unwrap(),
                expected
            );
            continue;
        }
        assert_eq!(Case::from_toml_str(&text).unwrap(), Case::defaults(kind));
    }
    assert_eq!(
        Case::from_toml_str("").unwrap(),
        Case::defaults(GeometryKind::DamBreak)
    );
}

#[test]
fn shear_flows_default_their_sound_speed_and_wall_strength() {
    let case = Case::from_toml_str("[geometry]\nkind = \"channel\"\n").unwrap();
    assert_eq!(case.eos.sound_speed, Some(0.01));
    assert_eq!(case.walls.lj_strength, Some(0.01 * 0.01));
    assert_eq!(
        (
            case.artificial_viscosity.alpha,
            case.artificial_viscosity.beta
        ),
        (0.0, 0.0)
    );
    assert_eq!(case.output.frame_interval, 0.1);
    assert!(case.output.snapshots.is_empty());
    // A tank has neither unless the file gives them.
    let case = Case::from_toml_str("").unwrap();
    assert_eq!((case.eos.sound_speed, case.walls.lj_strength), (None, None));
}

/// Guards a shipped case against a change of the channel's defaults: the file
/// gives only some keys, and the others must come out as they always have.
#[test]
fn poiseuille_is_its_keys_over_the_channel_defaults() {
    let mut expected = Case::defaults(GeometryKind::Channel);
    expected.name = "poiseuille".to_owned();
    expected.viscosity = ViscosityName::Laplacian;
    expected.resolution.particles_per_depth = Some(20);
    expected.walls.lj_strength = Some(1e-4);
    expected.walls.beta_max = 6.0;
    expected.surface.detect = false;
    expected.time.end = 1.0;
    expected.output.frame_interval = 0.05;
    assert_eq!(Case::from_toml_str(POISEUILLE).unwrap(), expected);
    assert_eq!(
        (
            expected.eos.sound_speed,
            expected.fluid.gravity,
            expected.time.cfl
        ),
        (Some(0.01), 0.0, 0.25)
    );
    assert_eq!(expected.neighbours.skin, crate::solver::DEFAULT_SKIN);
}

#[test]
fn set_origin_is_named_for_text_too() {
    let err =
        Case::from_toml_str_with_overrides("", &set(&[("resolution.preset", "fien")])).unwrap_err();
    assert_eq!(
        err.to_string(),
        "--set resolution.preset=fien: resolution.preset: unknown value \"fien\", \
         did you mean `fine`? allowed: coarse, medium, fine"
    );
    assert!(matches!(err.origin(), Some(Origin::Set { key, .. }) if key == "resolution.preset"));
    assert_eq!(err.key(), Some("resolution.preset"));
    // A key the text gives has no place: the text is not a file.
    let err = Case::from_toml_str_with_overrides("[time]\ncfl = 2\n", &set(&[("time.end", "1")]))
        .unwrap_err();
    assert_eq!(err.origin(), None);
}
