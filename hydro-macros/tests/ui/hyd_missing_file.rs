// A missing file says where paths are resolved from.
hydro_macros::hydro_model!(Fig16 from "no/such/file.hyd");

fn main() {}
