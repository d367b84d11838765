//! A simulator study's bands on their own (docs/statistics.md §1.1): a list checked field by
//! field, or a scan cut into bands of a fraction of an octave each.

use super::definition::*;
use super::road_grid::Edges;
use crate::validation::{has_control, ValidationErrors};
use unicode_normalization::UnicodeNormalization;

/// Group names a band may not take.
const RESERVED: [&str; 3] = ["speed", "rest", "phases"];

/// The bands of `bands`, a scan expanded, with the path of each band's fields (`model.bands[i]`,
/// or `model.bands.scan` for every band of a scan); `None` when the scan itself is wrong.
pub fn resolve(bands: &Bands, errors: &mut ValidationErrors) -> Option<(Vec<Band>, Paths)> {
    match bands {
        Bands::List(list) => Some((list.clone(), Paths::List)),
        Bands::Scan(doc) => scan(&doc.scan, errors).map(|b| (b, Paths::Scan)),
    }
}

/// Where a band's errors are reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Paths {
    /// `model.bands[i]` and its fields.
    List,
    /// `model.bands.scan`: the bands were made from it.
    Scan,
}

impl Paths {
    /// The path of band `i`.
    pub fn band(self, i: usize) -> String {
        match self {
            Paths::List => format!("model.bands[{i}]"),
            Paths::Scan => "model.bands.scan".to_string(),
        }
    }

    /// The path of field `name` of band `i`.
    fn field(self, i: usize, name: &str) -> String {
        match self {
            Paths::List => format!("model.bands[{i}].{name}"),
            Paths::Scan => "model.bands.scan".to_string(),
        }
    }
}

/// A number with three significant digits and no trailing zeros, for band names (`0.707`,
/// `1.41`, `100`).
fn short(x: f64) -> String {
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    let text = format!("{x:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// The bands of a scan: edges `min 2^(i / per_octave)` from `min` until `max`, which closes the
/// last band (shorter than the others when the range is not a whole number of steps); named by
/// their edges, `"2-4 m"` or `"1.41-2 Hz"`.
pub fn scan(scan: &BandScan, errors: &mut ValidationErrors) -> Option<Vec<Band>> {
    let before = errors.errors.len();
    let (unit, lo_bound, hi_bound) = match scan.unit {
        ScanUnit::Wavelength => ("m", 0.01, 1e4),
        ScanUnit::Hz => ("Hz", 1e-3, 1e4),
    };
    errors.range("model.bands.scan.min", scan.min, lo_bound, hi_bound);
    errors.range("model.bands.scan.max", scan.max, lo_bound, hi_bound);
    errors.check(
        (1..=MAX_PER_OCTAVE).contains(&scan.per_octave),
        "model.bands.scan.per_octave",
        format!(
            "must be an integer in [1, {MAX_PER_OCTAVE}], got {}",
            scan.per_octave
        ),
    );
    if errors.errors.len() > before {
        return None;
    }
    if scan.min >= scan.max {
        errors.push(
            "model.bands.scan.max",
            format!(
                "must exceed model.bands.scan.min = {} {unit}, got {} {unit}",
                scan.min, scan.max
            ),
        );
        return None;
    }
    let p = f64::from(scan.per_octave);
    // A range within a millionth of a step of a whole number of steps is that number.
    let count = (p * (scan.max / scan.min).log2() - 1e-6).ceil().max(1.0) as usize;
    if count > MAX_GROUPS {
        errors.push(
            "model.bands.scan.per_octave",
            format!(
                "the scan makes {count} bands of {} {unit} to {} {unit}; at most {MAX_GROUPS} \
                 bands are allowed: lower per_octave or narrow min..max",
                scan.min, scan.max
            ),
        );
        return None;
    }
    let edge = |i: usize| {
        if i == count {
            scan.max
        } else {
            scan.min * (i as f64 / p).exp2()
        }
    };
    Some(
        (0..count)
            .map(|i| {
                let (a, b) = (edge(i), edge(i + 1));
                let name = format!("{}-{} {unit}", short(a), short(b));
                match scan.unit {
                    ScanUnit::Wavelength => Band {
                        name,
                        min_wavelength_m: Some(a),
                        max_wavelength_m: Some(b),
                        ..Band::default()
                    },
                    ScanUnit::Hz => Band {
                        name,
                        min_hz: Some(a),
                        max_hz: Some(b),
                        ..Band::default()
                    },
                }
            })
            .collect(),
    )
}

/// The bands on their own: their count first (a longer list is not examined), then names and
/// edges (one pair per band, every band in one unit), then overlaps by one sort on the lower
/// edge; linear in the bands apart from the sort. Their edges when the bands are fine.
pub fn check(bands: &[Band], paths: Paths, errors: &mut ValidationErrors) -> Option<Vec<Edges>> {
    let before = errors.errors.len();
    if bands.len() > MAX_GROUPS {
        errors.push(
            "model.bands",
            format!("at most {MAX_GROUPS} bands, got {}", bands.len()),
        );
        return None;
    }
    let mut names = std::collections::HashMap::new();
    let mut edges = Vec::with_capacity(bands.len());
    for (i, b) in bands.iter().enumerate() {
        let field = paths.band(i);
        let chars = b.name.chars().count();
        // Names are compared as they look: after Unicode NFC normalisation (`é` written as one
        // character or as `e` and an accent is one name), and reserved names whatever their
        // case and surrounding spaces (docs/statistics.md §1.1).
        let key: String = b.name.nfc().collect();
        if b.name.trim().is_empty() || RESERVED.contains(&key.trim().to_lowercase().as_str()) {
            errors.push(
                paths.field(i, "name"),
                "must be a non-empty name other than speed, rest and phases (in any case, \
                 with or without spaces around it)",
            );
        } else if has_control(&b.name) {
            errors.push(
                paths.field(i, "name"),
                "must hold no control characters (line breaks, escapes, bidirectional \
                 overrides)",
            );
        } else if chars > MAX_BAND_NAME_CHARS {
            errors.push(
                paths.field(i, "name"),
                format!("must be at most {MAX_BAND_NAME_CHARS} characters, got {chars}"),
            );
        } else if let Some(j) = names.insert(key, i) {
            errors.push(
                paths.field(i, "name"),
                format!("`{}` names two bands ({} too)", b.name, paths.band(j)),
            );
        }
        let Some(e) = Edges::of(b) else {
            errors.push(
                field,
                "must give one pair of edges: min_hz and max_hz (a temporal road), or \
                 min_wavelength_m and max_wavelength_m, or min_cycles_per_m and \
                 max_cycles_per_m (a spatial road)",
            );
            continue;
        };
        let (lo_name, hi_name, lo_bound, hi_bound) = match e {
            Edges::Hz(..) => ("min_hz", "max_hz", 0.0, 1e4),
            Edges::Wavelength(..) => ("min_wavelength_m", "max_wavelength_m", 1e-3, 1e5),
            Edges::CyclesPerM(..) => ("min_cycles_per_m", "max_cycles_per_m", 0.0, 1e3),
        };
        let (lo, hi) = e.pair();
        errors.range(paths.field(i, lo_name), lo, lo_bound, hi_bound);
        errors.range(paths.field(i, hi_name), hi, lo_bound, hi_bound);
        let unit = e.unit();
        if lo.is_finite() && hi.is_finite() && lo >= hi {
            errors.push(
                paths.field(i, hi_name),
                format!("must exceed {lo_name} = {lo} {unit}, got {hi} {unit}"),
            );
        }
        if let Some(first) = edges.first().copied().map(|f: (usize, Edges)| f.1) {
            if std::mem::discriminant(&first) != std::mem::discriminant(&e) {
                errors.push(
                    field,
                    format!(
                        "is given in {unit} while {} is in {}: give every band in one unit",
                        paths.band(edges[0].0),
                        first.unit()
                    ),
                );
            }
        }
        edges.push((i, e));
    }
    // Overlaps among the bands whose edges are usable, in the first band's unit, whatever else
    // is wrong.
    let unit_of = |e: &Edges| std::mem::discriminant(e);
    let usable: Vec<(usize, Edges)> = edges
        .iter()
        .copied()
        .filter(|(_, e)| {
            let (lo, hi) = e.pair();
            lo < hi && unit_of(e) == unit_of(&edges[0].1)
        })
        .collect();
    overlaps(bands, &usable, paths, errors);
    (errors.errors.len() == before).then(|| edges.into_iter().map(|(_, e)| e).collect())
}

/// Reports every band of `edges` (index, edges) that overlaps another.
fn overlaps(bands: &[Band], edges: &[(usize, Edges)], paths: Paths, errors: &mut ValidationErrors) {
    // Sorted by lower edge, a band overlaps an earlier one exactly when it starts below the
    // largest upper edge so far; each is reported against the band that reaches furthest.
    let pair = |i: usize| edges[i].1.pair();
    let mut order: Vec<usize> = (0..edges.len()).collect();
    order.sort_by(|&a, &b| pair(a).0.total_cmp(&pair(b).0).then(a.cmp(&b)));
    let mut reach: Option<usize> = None;
    for &i in &order {
        let (lo, hi) = pair(i);
        if let Some(j) = reach {
            if lo < pair(j).1 {
                let (first, later) = if j < i { (j, i) } else { (i, j) };
                let ((fl, fh), (ll, lh)) = (pair(first), pair(later));
                let unit = edges[i].1.unit();
                let (first, later) = (edges[first].0, edges[later].0);
                errors.push(
                    paths.band(later),
                    format!(
                        "[{ll}, {lh}) {unit} overlaps {} `{}` [{fl}, {fh}) {unit}",
                        paths.band(first),
                        bands[first].name
                    ),
                );
            }
        }
        if reach.is_none_or(|j| hi > pair(j).1) {
            reach = Some(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(errors: &ValidationErrors) -> Vec<String> {
        errors.errors.iter().map(|e| e.field.clone()).collect()
    }

    #[test]
    fn an_octave_scan_doubles_its_edges_and_closes_at_max() {
        let mut errors = ValidationErrors::new();
        let s = BandScan {
            unit: ScanUnit::Wavelength,
            min: 0.5,
            max: 100.0,
            per_octave: 1,
        };
        let bands = scan(&s, &mut errors).unwrap();
        // log2(200) = 7.64: seven whole octaves and a last band 64-100 m.
        let names: Vec<&str> = bands.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(
            names,
            ["0.5-1 m", "1-2 m", "2-4 m", "4-8 m", "8-16 m", "16-32 m", "32-64 m", "64-100 m"]
        );
        assert_eq!(bands[7].max_wavelength_m, Some(100.0));
        assert!(check(&bands, Paths::Scan, &mut errors).is_some());
        let third = scan(
            &BandScan {
                unit: ScanUnit::Hz,
                min: 1.0,
                max: 8.0,
                per_octave: 3,
            },
            &mut errors,
        )
        .unwrap();
        assert_eq!(third.len(), 9);
        assert_eq!(third[1].name, "1.26-1.59 Hz");
        assert!(errors.is_empty());
    }

    #[test]
    fn bad_scans_and_mixed_units_name_their_fields() {
        let mut errors = ValidationErrors::new();
        let s = BandScan {
            unit: ScanUnit::Wavelength,
            min: 0.01,
            max: 1e4,
            per_octave: 12,
        };
        assert!(scan(&s, &mut errors).is_none());
        assert_eq!(fields(&errors), ["model.bands.scan.per_octave"]);
        let mut errors = ValidationErrors::new();
        let s = BandScan {
            min: 8.0,
            max: 2.0,
            per_octave: 0,
            ..s
        };
        assert!(scan(&s, &mut errors).is_none());
        assert_eq!(fields(&errors), ["model.bands.scan.per_octave"]);
        let mut errors = ValidationErrors::new();
        assert!(scan(&BandScan { per_octave: 1, ..s }, &mut errors).is_none());
        assert_eq!(fields(&errors), ["model.bands.scan.max"]);
        let bands = [
            Band {
                name: "a".into(),
                min_wavelength_m: Some(1.0),
                max_wavelength_m: Some(2.0),
                ..Band::default()
            },
            Band {
                name: "b".into(),
                min_cycles_per_m: Some(0.1),
                max_cycles_per_m: Some(0.2),
                ..Band::default()
            },
            Band {
                name: "c".into(),
                min_hz: Some(1.0),
                max_wavelength_m: Some(2.0),
                ..Band::default()
            },
            Band {
                name: "d".into(),
                min_wavelength_m: Some(1.5),
                max_wavelength_m: Some(3.0),
                ..Band::default()
            },
        ];
        let mut errors = ValidationErrors::new();
        assert!(check(&bands, Paths::List, &mut errors).is_none());
        // The unit mismatch, the missing pair, and d's overlap with a all at once.
        assert_eq!(
            fields(&errors),
            ["model.bands[1]", "model.bands[2]", "model.bands[3]"]
        );
        let mut errors = ValidationErrors::new();
        assert!(check(
            &[bands[0].clone(), bands[3].clone()],
            Paths::List,
            &mut errors
        )
        .is_none());
        assert_eq!(fields(&errors), ["model.bands[1]"]);
        assert!(errors.errors[0]
            .message
            .contains("overlaps model.bands[0] `a`"));
    }

    #[test]
    fn names_are_compared_as_they_look_and_hold_no_control_characters() {
        let band = |name: &str, lo: f64| Band {
            name: name.into(),
            min_hz: Some(lo),
            max_hz: Some(lo + 1.0),
            ..Band::default()
        };
        let names = |list: &[&str]| {
            let bands: Vec<Band> = list
                .iter()
                .enumerate()
                .map(|(i, n)| band(n, 2.0 * i as f64))
                .collect();
            let mut errors = ValidationErrors::new();
            check(&bands, Paths::List, &mut errors);
            fields(&errors)
        };
        // `é` as one code point (NFC) and as `e` + U+0301 (NFD) look identical: one name.
        assert_eq!(names(&["\u{e9}", "e\u{301}"]), ["model.bands[1].name"]);
        assert!(names(&["\u{e9}", "e"]).is_empty());
        // Reserved names in any case, with spaces around them.
        for reserved in ["Rest", " rest", "SPEED ", "Phases"] {
            assert_eq!(names(&[reserved]), ["model.bands[0].name"], "{reserved:?}");
        }
        for control in ["a\u{1}", "a\r\nb", "\u{1b}[31mred"] {
            assert_eq!(names(&[control]), ["model.bands[0].name"], "{control:?}");
        }
        assert!(names(&["restful", "low speed range"]).is_empty());
    }
}
