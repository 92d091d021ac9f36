// A model error (here, an unknown without an equation) names the model and counts.
hydro_macros::hydro_model!(
    Open,
    r#"model Open
  Real x(start = 1, fixed = true), y;
equation
  der(x) = -x;
end Open;
"#
);

fn main() {}
