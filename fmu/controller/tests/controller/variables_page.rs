//! The book's page of the controller's variables is what the variable table renders (the same
//! model description the FMU's XML is written from), so the committed page cannot drift.

use nsa_controller_fmu::ControllerFmu;
use nsa_fmi2::export::{build_table, doc::variables_markdown};

#[test]
fn variables_page_is_the_committed_one() {
    let table = build_table::<ControllerFmu>().expect("the controller's variable table");
    let page = variables_markdown(table.model_description());
    assert!(page.contains("`alpha[1]`") && page.contains("## Parameters"));
    nsa_fmi2_testing::assert_generated_page(&page, "docs/src/reference/variables/NsaController.md");
}
