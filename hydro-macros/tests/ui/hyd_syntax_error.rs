// A syntax error in the .hyd text is a compile error at its line and column.
hydro_macros::hydro_model!(
    Bad,
    r#"model Bad
  Real x
equation
  der(x) = -x;
end Bad;
"#
);

fn main() {}
