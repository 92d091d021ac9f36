//! The two backends, from one IR, give the same numbers: the native types of
//! `models` (generated Rust) and the interpreted tape agree on every output
//! of every model of the repository to 1e-12 relative, and so do their
//! Jacobians.

use hydro::interpreted::InterpretedModel;
use hydro::{Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

fn interpreted(model: &str) -> InterpretedModel {
    interpreted_in(None, model)
}

/// `model` of the built-in library, or of the built-in library plus `file`
/// (relative to this crate, with its user library on the path).
fn interpreted_in(file: Option<&str>, model: &str) -> InterpretedModel {
    let lib = match file {
        Some(f) => {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
            Library::for_file_on(&root.join(f), f, &[root.join("userlib")])
        }
        None => {
            let mut lib = Library::new();
            lib.load(&Library::builtin_dir());
            lib
        }
    };
    match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

fn agree<N: Model>(name: &str, native: &N, t_end: f64) {
    agree_in(None, name, native, t_end);
}

fn agree_in<N: Model>(file: Option<&str>, name: &str, native: &N, t_end: f64) {
    let interp = interpreted_in(file, name);
    assert_eq!(native.n_states(), interp.n_states(), "{name}");
    assert_eq!(native.n_outputs(), interp.n_outputs(), "{name}");
    let opts = SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(t_end / 200.0),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-6),
            atol: Tolerance::Scalar(1e-8),
            ..Default::default()
        },
    };
    let a = hydro::simulate(native, &opts)
        .map_err(|e| e.0)
        .expect("native runs");
    let b = hydro::simulate(&interp, &opts)
        .map_err(|e| e.0)
        .expect("interpreted runs");
    assert_eq!(a.names, b.names, "{name}");
    assert_eq!(a.t.len(), b.t.len(), "{name}");
    assert_eq!(a.stats.steps, b.stats.steps, "{name}: same steps");
    for j in 0..a.names.len() {
        let (ca, cb) = (
            a.column(&a.names[j]).unwrap_or_default(),
            b.column(&a.names[j]).unwrap_or_default(),
        );
        for (x, y) in ca.iter().zip(&cb) {
            let scale = x.abs().max(y.abs()).max(1e-300);
            assert!(
                (x - y).abs() <= 1e-12 * scale,
                "{name}: {} native {x} interpreted {y}",
                a.names[j]
            );
        }
    }
    // The Jacobians at the final state.
    let n = native.n_states() + native.n_algebraic();
    let y = &a.final_state;
    let (x, z) = y.split_at(native.n_states());
    let mut modes = vec![false; native.n_zero_crossings()];
    native.initial_modes(t_end, x, z, &mut modes);
    let (mut ja, mut jb) = (vec![0.0; n * n], vec![0.0; n * n]);
    assert!(native.jacobian_dense(t_end, x, z, &modes, &mut ja));
    assert!(interp.jacobian_dense(t_end, x, z, &modes, &mut jb));
    assert_eq!(ja, jb, "{name}: Jacobians");
}

#[test]
fn native_and_interpreted_agree_on_the_system_models() {
    agree("Fig16", &models::Fig16::default(), 5.0);
    agree("Fig17", &models::Fig17::default(), 5.0);
    agree("Platform4", &models::Platform4::default(), 2.0);
    agree("LiftingSystem", &models::LiftingSystem::default(), 5.0);
}

// Fig16's generated code split into parts of 40 instructions (by
// `build.rs`): the registers passed between the parts must reproduce the
// interpreter exactly, as the unsplit code does.
mod in_parts {
    include!(concat!(env!("OUT_DIR"), "/fig16_in_parts.rs"));
}

#[test]
fn code_split_into_parts_agrees_with_the_interpreter() {
    let native = in_parts::Fig16InParts::default();
    agree("Fig16", &native, 5.0);
    // The sparse Jacobian and the zero crossings at the start, too.
    let interp = interpreted("Fig16");
    let (n, nz) = (native.n_states(), native.n_algebraic());
    let (mut x, mut z) = (vec![0.0; n], vec![0.0; nz]);
    native.start(&mut x, &mut z);
    let mut modes = vec![false; native.n_zero_crossings()];
    native.initial_modes(0.0, &x, &z, &mut modes);
    let k = native.jacobian_pattern().len();
    assert_eq!(native.jacobian_pattern(), interp.jacobian_pattern());
    let (mut va, mut vb) = (vec![0.0; k], vec![0.0; k]);
    assert!(native.jacobian_sparse(0.0, &x, &z, &modes, &mut va));
    assert!(interp.jacobian_sparse(0.0, &x, &z, &modes, &mut vb));
    assert_eq!(va, vb);
    // Parameters recomputed in parts: a change is followed by the derived ones.
    let mut native = native;
    let mut interp = interp;
    for (name, value) in [("F_A", 61e3), ("divider.d_s", 9e-3)] {
        native.set(name, value).expect("a parameter of Fig16");
        let i = interp.parameter_index(name).expect("a parameter of Fig16");
        interp.set_parameter(i, value);
    }
    assert_eq!(native.n_parameters(), interp.n_parameters());
    for i in 0..native.n_parameters() {
        assert_eq!(
            native.parameter(i),
            interp.parameter(i),
            "{}",
            interp.parameter_name(i)
        );
    }
    let m = native.n_zero_crossings();
    let (mut za, mut zb) = (vec![0.0; m], vec![0.0; m]);
    native.zero_crossings(0.0, &x, &z, &modes, &mut za);
    interp.zero_crossings(0.0, &x, &z, &modes, &mut zb);
    assert_eq!(za, zb);
}

#[test]
fn native_parameters_are_named_and_derived_ones_follow() {
    let mut m = models::LiftingSystem::default();
    let i = models::LiftingSystem::F_A;
    assert_eq!(m.parameter_name(i), "F_A");
    assert_eq!(m.parameter(i), 50e3);
    let im = m.parameter_index("cylA.m").expect("derived parameter");
    let g = 9.81;
    assert!((m.parameter(im) - 50e3 / g).abs() < 1e-9);
    m.set("F_A", 60e3).expect("settable");
    assert!(
        (m.parameter(im) - 60e3 / g).abs() < 1e-9,
        "m_A = F_A/g recomputed"
    );
    // The start on the stop follows too: x = -m g / k_e.
    let mut x = vec![0.0; m.n_states()];
    m.start(&mut x, &mut []);
    let ix = (0..m.n_states())
        .find(|&k| m.state_name(k) == "cylA.x")
        .expect("state");
    assert!((x[ix] + 60e3 / 1e8).abs() < 1e-15);
    assert!(m.set("no_such", 1.0).is_err());
    assert!(m.set("F_A", f64::NAN).is_err());
    // A final parameter (the piston area, fixed by the diameter) is part
    // of the model, not a setting: refused natively and interpreted, and
    // left as it was.
    let isc = m.parameter_index("cylA.Sc").expect("final parameter");
    assert!(m.parameter_is_final(isc));
    let sc = m.parameter(isc);
    assert!(matches!(
        m.set("cylA.Sc", 1.0),
        Err(hydro::model::ParameterError::Final(_))
    ));
    assert_eq!(m.parameter(isc), sc);
    let mut interp = interpreted("LiftingSystem");
    assert!(matches!(
        hydro::model::set_parameter_by_name(&mut interp, "cylA.Sc", 1.0),
        Err(hydro::model::ParameterError::Final(_))
    ));
    assert_eq!(interp.parameter(isc), sc);
}

mod rigs {
    hydro::hydro_model!(OrificeCharacteristic = Hydro.Examples.OrificeCharacteristic from "../models/Hydro/Examples/OrificeCharacteristic.hyd");
    hydro::hydro_model!(PumpCharacteristic = Hydro.Examples.PumpCharacteristic from "../models/Hydro/Examples/PumpCharacteristic.hyd");
    hydro::hydro_model!(ReliefCharacteristic = Hydro.Examples.ReliefCharacteristic from "../models/Hydro/Examples/ReliefCharacteristic.hyd");
    hydro::hydro_model!(VolumeCompression = Hydro.Examples.VolumeCompression from "../models/Hydro/Examples/VolumeCompression.hyd");
    hydro::hydro_model!(CylinderOnStop = Hydro.Examples.CylinderOnStop from "../models/Hydro/Examples/CylinderOnStop.hyd");
    hydro::hydro_model!(DividerStatic = Hydro.Examples.DividerStatic from "../models/Hydro/Examples/DividerStatic.hyd");
    hydro::hydro_model!(LiftAndLower = Hydro.Examples.LiftAndLower from "../models/Hydro/Examples/LiftAndLower.hyd");
    hydro::hydro_model!(PipeWave = Hydro.Examples.PipeWave from "../models/Hydro/Examples/PipeWave.hyd");
    hydro::hydro_model!(PositionControl = Hydro.Examples.PositionControl from "../models/Hydro/Examples/PositionControl.hyd");
    hydro::hydro_model!(LiftingSystemPipe from "../models/lifting_system.hyd");
    hydro::hydro_model!(DiscreteBlocks = Hydro.Examples.DiscreteBlocks from "../models/Hydro/Examples/DiscreteBlocks.hyd");
    hydro::hydro_model!(ClosedLoopSync = Hydro.Examples.ClosedLoopSync from "../models/Hydro/Examples/ClosedLoopSync.hyd");
}

#[test]
fn native_and_interpreted_agree_on_every_example_model() {
    agree(
        "Hydro.Examples.OrificeCharacteristic",
        &rigs::OrificeCharacteristic::default(),
        1.0,
    );
    agree(
        "Hydro.Examples.PumpCharacteristic",
        &rigs::PumpCharacteristic::default(),
        1.0,
    );
    agree(
        "Hydro.Examples.ReliefCharacteristic",
        &rigs::ReliefCharacteristic::default(),
        2.0,
    );
    agree(
        "Hydro.Examples.VolumeCompression",
        &rigs::VolumeCompression::default(),
        1.0,
    );
    agree(
        "Hydro.Examples.CylinderOnStop",
        &rigs::CylinderOnStop::default(),
        1.0,
    );
    agree(
        "Hydro.Examples.DividerStatic",
        &rigs::DividerStatic::default(),
        1.0,
    );
    agree(
        "Hydro.Examples.LiftAndLower",
        &rigs::LiftAndLower::default(),
        2.0,
    );
    agree("Hydro.Examples.PipeWave", &rigs::PipeWave::default(), 0.05);
    agree(
        "Hydro.Examples.DiscreteBlocks",
        &rigs::DiscreteBlocks::default(),
        4.0,
    );
    agree(
        "Hydro.Examples.ClosedLoopSync",
        &rigs::ClosedLoopSync::default(),
        0.5,
    );
    agree(
        "LiftingSystemPipe",
        &rigs::LiftingSystemPipe::default(),
        2.0,
    );
}

mod data {
    hydro::hydro_model!(AlgebraicLoop = Test from "../hydro-dsl/tests/data/codegen/algebraic_loop.hyd");
    hydro::hydro_model!(BouncingStop = Test from "../hydro-dsl/tests/data/codegen/bouncing_stop.hyd");
    hydro::hydro_model!(Decay = Test from "../hydro-dsl/tests/data/codegen/decay.hyd");
    hydro::hydro_model!(InitialEquation = Test from "../hydro-dsl/tests/data/codegen/initial_equation.hyd");
    hydro::hydro_model!(Connections = Test from "../hydro-dsl/tests/data/flatten/connections.hyd");
    hydro::hydro_model!(FunctionsInlined = Test from "../hydro-dsl/tests/data/flatten/functions_inlined.hyd");
    hydro::hydro_model!(IfEquation = Test from "../hydro-dsl/tests/data/flatten/if_equation.hyd");
    hydro::hydro_model!(Modifications = Test from "../hydro-dsl/tests/data/flatten/modifications.hyd");
    hydro::hydro_model!(Lag from "tests/data/initialization.hyd");
    hydro::hydro_model!(OnOutput from "tests/data/initialization.hyd");
    hydro::hydro_model!(DaeAtRest from "tests/data/initialization.hyd");
    hydro::hydro_model!(SteadyNode from "tests/data/initialization.hyd");
    hydro::hydro_model!(UsesMyLib from "tests/data/uses_mylib.hyd");
    hydro::hydro_model!(ImportForms from "tests/data/uses_mylib.hyd");
    hydro::hydro_model!(Pulses from "tests/data/pulses.hyd");
    hydro::hydro_model!(StateSpace from "idioms/arrays.hyd");
    hydro::hydro_model!(HeatRod from "idioms/arrays.hyd");
    hydro::hydro_model!(Robertson from "idioms/arrays.hyd");
    hydro::hydro_model!(SegmentedLine from "idioms/arrays.hyd");
    hydro::hydro_model!(ArrayFunctions from "idioms/arrays.hyd");
}

/// The models of the test data, as the other tests use them.
#[test]
fn native_and_interpreted_agree_on_the_test_data_models() {
    let codegen = |f: &str| format!("../hydro-dsl/tests/data/codegen/{f}");
    let flatten = |f: &str| format!("../hydro-dsl/tests/data/flatten/{f}");
    let f = codegen("algebraic_loop.hyd");
    agree_in(Some(&f), "Test", &data::AlgebraicLoop::default(), 1.0);
    let f = codegen("bouncing_stop.hyd");
    agree_in(Some(&f), "Test", &data::BouncingStop::default(), 2.0);
    let f = codegen("decay.hyd");
    agree_in(Some(&f), "Test", &data::Decay::default(), 1.0);
    let f = codegen("initial_equation.hyd");
    agree_in(Some(&f), "Test", &data::InitialEquation::default(), 1.0);
    let f = flatten("connections.hyd");
    agree_in(Some(&f), "Test", &data::Connections::default(), 1.0);
    let f = flatten("functions_inlined.hyd");
    agree_in(Some(&f), "Test", &data::FunctionsInlined::default(), 1.0);
    let f = flatten("if_equation.hyd");
    agree_in(Some(&f), "Test", &data::IfEquation::default(), 1.0);
    let f = flatten("modifications.hyd");
    agree_in(Some(&f), "Test", &data::Modifications::default(), 1.0);
    let f = Some("tests/data/initialization.hyd");
    agree_in(f, "Lag", &data::Lag::default(), 1.0);
    agree_in(f, "OnOutput", &data::OnOutput::default(), 1.0);
    agree_in(f, "DaeAtRest", &data::DaeAtRest::default(), 1.0);
    agree_in(f, "SteadyNode", &data::SteadyNode::default(), 1.0);
    let f = Some("tests/data/uses_mylib.hyd");
    agree_in(f, "UsesMyLib", &data::UsesMyLib::default(), 1.0);
    agree_in(f, "ImportForms", &data::ImportForms::default(), 1.0);
    let f = Some("tests/data/pulses.hyd");
    agree_in(f, "Pulses", &data::Pulses::default(), 1.0);
    let f = Some("idioms/arrays.hyd");
    agree_in(f, "StateSpace", &data::StateSpace::default(), 3.0);
    agree_in(f, "HeatRod", &data::HeatRod::default(), 20.0);
    agree_in(f, "Robertson", &data::Robertson::default(), 40.0);
    agree_in(f, "SegmentedLine", &data::SegmentedLine::default(), 5.0);
    agree_in(f, "ArrayFunctions", &data::ArrayFunctions::default(), 1.0);
}

// A slice shorter than the `Model` contract asks for is the caller's bug:
// the generated code refuses it naming the argument and the length, rather
// than reading past its end or failing at some later index.
#[test]
#[should_panic(expected = "`x` must hold at least 11 values")]
fn native_code_names_a_short_state_slice() {
    let m = models::Fig16::default();
    let modes = vec![false; m.n_zero_crossings()];
    let mut dx = [0.0; 11];
    m.eval(0.0, &[0.0; 3], &[], &modes, &mut dx, &mut []);
}
