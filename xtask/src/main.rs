//! xtask: the developer task runner (`cargo xtask …`).
fn main() {}
