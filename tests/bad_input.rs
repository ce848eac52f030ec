//! Guards the promise that bad input stops before any work with a message naming the
//! offending key: each malformed or non-physical case text below must be an error
//! whose message contains that key.

use sphlab::case::{Case, CaseError, DAM_BREAK_WET_BED, HYDROSTATIC_2D, HYDROSTATIC_3D};

/// Parses `text` (with `--set` overrides), expects an error naming `key`, returns it.
fn rejects(text: &str, overrides: &[(&str, &str)], key: &str) -> CaseError {
    let overrides: Vec<(String, String)> = overrides
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    match Case::from_toml_str_with_overrides(text, &overrides) {
        Ok(case) => panic!("accepted a bad case (expected an error naming {key}): {case:?}"),
        Err(err) => {
            let message = err.to_string();
            assert!(
                message.contains(key),
                "message does not name {key}: {message}"
            );
            assert_eq!(err.exit_code(), 2);
            err
        }
    }
}

#[test]
fn unknown_top_level_key() {
    let err = rejects("name = \"x\"\nkernal = \"cubic_spline\"\n", &[], "kernal");
    assert!(
        err.to_string().contains("kernel"),
        "lists what is allowed: {err}"
    );
}

#[test]
fn unknown_key_in_geometry() {
    let text = "[geometry]\nkind = \"dam_break\"\ntank_lenght = 1.5\n";
    rejects(text, &[], "geometry.tank_lenght");
}

#[test]
fn key_of_the_other_geometry_kind() {
    rejects(
        "[geometry]\nkind = \"hydrostatic\"\ngate_speed = 1.0\n",
        &[],
        "geometry.gate_speed",
    );
}

#[test]
fn unknown_geometry_kind() {
    let err = rejects("[geometry]\nkind = \"wave_tank\"\n", &[], "geometry.kind");
    assert!(err.to_string().contains("dam_break, hydrostatic"), "{err}");
}

#[test]
fn unknown_key_in_a_section() {
    rejects("[time]\nend = 0.6\nstop = 1.0\n", &[], "time.stop");
}

#[test]
fn wrong_type_string_for_number() {
    let err = rejects("[fluid]\ndensity = \"1000\"\n", &[], "fluid.density");
    assert!(err.to_string().contains("number"), "{err}");
}

#[test]
fn wrong_type_number_for_section() {
    rejects("fluid = 3\n", &[], "fluid");
}

#[test]
fn negative_viscosity() {
    let err = rejects("[fluid]\nviscosity = -1.0\n", &[], "fluid.viscosity");
    assert_eq!(err.to_string(), "fluid.viscosity: must be >= 0 (got -1)");
}

#[test]
fn zero_particles_per_depth() {
    rejects(
        "[resolution]\nparticles_per_depth = 0\n",
        &[],
        "resolution.particles_per_depth",
    );
}

#[test]
fn negative_particles_per_depth() {
    rejects(
        "[resolution]\nparticles_per_depth = -10\n",
        &[],
        "resolution.particles_per_depth",
    );
}

#[test]
fn fractional_particles_per_depth() {
    rejects(
        "[resolution]\nparticles_per_depth = 40.5\n",
        &[],
        "resolution.particles_per_depth",
    );
}

#[test]
fn reservoir_deeper_than_the_tank() {
    let text = "[geometry]\ntank_height = 0.3\nreservoir_depth = 0.4\n";
    rejects(text, &[], "geometry.reservoir_depth");
}

#[test]
fn gate_outside_the_tank() {
    let text = "[geometry]\ntank_length = 1.5\nreservoir_length = 1.6\n";
    rejects(text, &[], "geometry.reservoir_length");
    rejects(
        "[geometry]\nreservoir_length = -0.1\n",
        &[],
        "geometry.reservoir_length",
    );
}

#[test]
fn layer_deeper_than_the_reservoir() {
    let text = "[geometry]\nreservoir_depth = 0.15\nlayer_depth = 0.2\n";
    rejects(text, &[], "geometry.layer_depth");
}

#[test]
fn layer_thinner_than_a_particle() {
    rejects(
        "[geometry]\nlayer_depth = 0.001\n",
        &[],
        "geometry.layer_depth",
    );
}

#[test]
fn hydrostatic_depth_above_the_tank() {
    let text = "[geometry]\nkind = \"hydrostatic\"\ntank_height = 0.4\ndepth = 0.5\n";
    rejects(text, &[], "geometry.depth");
}

#[test]
fn cfl_above_one() {
    rejects("[time]\ncfl = 2\n", &[], "time.cfl");
}

#[test]
fn unknown_kernel_name() {
    let err = rejects("kernel = \"gaussian\"\n", &[], "kernel");
    assert_eq!(
        err.to_string(),
        "kernel: unknown value \"gaussian\", allowed: cubic_spline, wendland_c2, quintic_spline"
    );
}

#[test]
fn unknown_boundary_name() {
    let err = rejects("boundary = \"ghost\"\n", &[], "boundary");
    assert!(
        err.to_string().contains("morris, monaghan, reflective"),
        "{err}"
    );
}

#[test]
fn dimension_four() {
    rejects("dimension = 4\n", &[], "dimension");
}

#[test]
fn snapshot_after_end() {
    let text = "[time]\nend = 0.6\n[output]\nsnapshots = [0.1, 0.7]\n";
    rejects(text, &[], "output.snapshots");
}

#[test]
fn negative_density() {
    rejects("[fluid]\ndensity = -1000.0\n", &[], "fluid.density");
}

#[test]
fn non_finite_value() {
    rejects("[fluid]\ngravity = nan\n", &[], "fluid.gravity");
    rejects("[time]\nend = inf\n", &[], "time.end");
}

#[test]
fn gamma_of_one() {
    rejects("[eos]\ngamma = 1.0\n", &[], "eos.gamma");
}

#[test]
fn zero_fixed_step() {
    rejects("[time]\ndt = 0.0\n", &[], "time.dt");
}

#[test]
fn invalid_toml_syntax() {
    let err = Case::from_toml_str("[fluid\ndensity = 1000.0\n").unwrap_err();
    assert!(matches!(err, CaseError::Parse { .. }), "{err:?}");
    let message = err.to_string();
    assert!(message.contains("line 1"), "names the line: {message}");
}

#[test]
fn duplicate_key() {
    let err = Case::from_toml_str("[time]\nend = 0.6\nend = 0.7\n").unwrap_err();
    assert!(matches!(err, CaseError::Parse { .. }), "{err:?}");
    assert!(err.to_string().contains("end"), "{err}");
}

#[test]
fn bad_set_key() {
    let err = rejects(DAM_BREAK_WET_BED, &[("time.stop", "1.0")], "time.stop");
    assert!(matches!(err, CaseError::UnknownKey { .. }), "{err:?}");
    rejects(DAM_BREAK_WET_BED, &[("solver.order", "2")], "solver.order");
}

#[test]
fn bad_set_value() {
    rejects(
        DAM_BREAK_WET_BED,
        &[("resolution.preset", "ultra")],
        "resolution.preset",
    );
    rejects(
        DAM_BREAK_WET_BED,
        &[("fluid.viscosity", "-1")],
        "fluid.viscosity",
    );
    rejects(DAM_BREAK_WET_BED, &[("time.end", "soon")], "time.end");
}

#[test]
fn missing_file() {
    let path = std::env::temp_dir().join("sphlab-no-such-case.toml");
    let err = Case::from_file(&path).unwrap_err();
    assert!(matches!(err, CaseError::Io { .. }), "{err:?}");
    assert!(
        err.to_string().contains("sphlab-no-such-case.toml"),
        "{err}"
    );
}

#[test]
fn valid_files_round_trip() {
    for text in [DAM_BREAK_WET_BED, HYDROSTATIC_2D, HYDROSTATIC_3D] {
        let case = Case::from_toml_str(text).expect("shipped case files are valid");
        let written = toml::to_string(&case).expect("a resolved case serialises");
        let again = Case::from_toml_str(&written).expect("a written case reads back");
        assert_eq!(again, case);
    }
}

#[test]
fn shipped_files_read_from_disk() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    for name in ["dam_break_wet_bed", "hydrostatic_2d", "hydrostatic_3d"] {
        let case = Case::from_file(dir.join(format!("{name}.toml"))).unwrap();
        assert_eq!(case.name, name);
    }
}

#[test]
fn surface_h_factor_out_of_range() {
    let err = rejects("[surface]\nh_factor = 0.5\n", &[], "surface.h_factor");
    assert!(err.to_string().contains("in [1, 4]"), "{err}");
    rejects("[surface]\nh_factor = 5\n", &[], "surface.h_factor");
    rejects("[surface]\nh_factor = nan\n", &[], "surface.h_factor");
    rejects(
        DAM_BREAK_WET_BED,
        &[("surface.h_factor", "0.9")],
        "surface.h_factor",
    );
}

#[test]
fn neighbour_skin_out_of_range() {
    let err = rejects("[neighbours]\nskin = -0.1\n", &[], "neighbours.skin");
    assert!(err.to_string().contains("in [0, 1]"), "{err}");
    rejects("[neighbours]\nskin = 1.5\n", &[], "neighbours.skin");
    rejects("[neighbours]\nskin = nan\n", &[], "neighbours.skin");
    rejects("[neighbours]\nradius = 0.1\n", &[], "neighbours.radius");
    rejects(
        DAM_BREAK_WET_BED,
        &[("neighbours.skin", "2")],
        "neighbours.skin",
    );
}

#[test]
fn surface_every_must_be_a_positive_integer() {
    let err = rejects("[surface]\nevery = 0\n", &[], "surface.every");
    assert_eq!(
        err.to_string(),
        "surface.every: must be an integer >= 1 (got 0)"
    );
    rejects("[surface]\nevery = -3\n", &[], "surface.every");
    let err = rejects("[surface]\nevery = 1.5\n", &[], "surface.every");
    assert!(err.to_string().contains("integer"), "{err}");
}

#[test]
fn surface_detect_must_be_a_boolean() {
    let err = rejects("[surface]\ndetect = \"yes\"\n", &[], "surface.detect");
    assert!(err.to_string().contains("true or false"), "{err}");
}

#[test]
fn unknown_key_in_surface() {
    let err = rejects("[surface]\nfactor = 2.0\n", &[], "surface.factor");
    assert!(
        err.to_string().contains("h_factor"),
        "lists what is allowed: {err}"
    );
    rejects(DAM_BREAK_WET_BED, &[("surface.k", "2")], "surface.k");
}

#[test]
fn unknown_simd_setting() {
    let err = rejects("simd = \"avx512\"\n", &[], "simd");
    assert!(err.to_string().contains("allowed: auto, off"), "{err}");
    rejects("simd = true\n", &[], "simd");
    rejects(DAM_BREAK_WET_BED, &[("simd", "sse")], "simd");
}
