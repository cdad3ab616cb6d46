//! Generated wall geometry: both maze templates get one box per wall cell.

use std::fmt::Write as _;

use super::layout::Layout;

/// The comment in each maze template that the wall boxes replace.
pub(crate) const WALL_MARKER: &str = "<!--WALLS-->";

/// One `<geom type="box">` per wall cell, named `wall_<row>_<col>`, centred at
/// `centre(row, col)`, with extra attributes (collision bits) appended.
pub(crate) fn wall_geoms(
    layout: &Layout,
    half_size: [f64; 3],
    centre: impl Fn(usize, usize) -> [f64; 3],
    attrs: &str,
) -> String {
    let [hx, hy, hz] = half_size;
    let mut xml = String::new();
    for (r, c) in layout.walls() {
        let [x, y, z] = centre(r, c);
        writeln!(
            xml,
            r#"<geom name="wall_{r}_{c}" type="box" pos="{x} {y} {z}" size="{hx} {hy} {hz}" {attrs}/>"#
        )
        .expect("writing to a String cannot fail");
    }
    xml
}
