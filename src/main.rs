//! The `turfsim` command: parse and dispatch only.
fn main() {
    println!("turfsim");
}
