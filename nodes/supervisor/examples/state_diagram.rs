//! Prints docs/mission_states.md: the mission's state diagram (Mermaid) and transition table,
//! written from `mission_supervisor::machine::TABLE`.
//!
//!   cargo run --release -p mission_supervisor --example state_diagram > docs/mission_states.md
fn main() {
    print!("{}", mission_supervisor::machine::document());
}
