//! HTML report.
pub fn render_html() {}
