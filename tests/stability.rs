//! The stability report's bounds, asserted (issue #6). The same cases and bounds as
//! `ashray stability` (which runs them at larger sizes); see src/stability/.
mod common;

use ashray::stability::{markdown, rays, Outcome};

fn assert_all_pass(outcomes: &[Outcome]) {
    let table = markdown(outcomes);
    println!("{table}");
    let failed: Vec<&Outcome> = outcomes.iter().filter(|o| !o.pass).collect();
    assert!(failed.is_empty(), "cases out of bounds:\n{table}");
}

#[test]
fn ray_sets_meet_their_bounds() {
    assert_all_pass(&rays::all(true));
}
