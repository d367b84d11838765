//! The export's CSV and gzip forms: the CSV read back equals the JSON export's values bit for
//! bit, gzip decompresses to the plain body's bytes, and an unknown `format` is a 400 naming
//! the field and the allowed values. Its choices of inputs: the same outputs with every input,
//! one column per group (the mean of its members) or none; `HEAD` says each one's size; an
//! unknown choice is a 400 naming `inputs`.

use crate::helpers::spawn_app;
use serde_json::{json, Value};
use std::io::Read;
use std::time::Duration;
use vbi_tests::Api;

/// `GET url` with optional `Accept-Encoding`: status, headers of interest and the raw body.
fn fetch(url: &str, encoding: Option<&str>) -> (u16, String, String, Vec<u8>) {
    let mut request = ureq::get(url).timeout(Duration::from_secs(30));
    if let Some(e) = encoding {
        request = request.set("Accept-Encoding", e);
    }
    let response = match request.call() {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => panic!("GET {url}: {e}"),
    };
    let status = response.status();
    let content_type = response.header("Content-Type").unwrap_or("").to_string();
    let content_encoding = response
        .header("Content-Encoding")
        .unwrap_or("")
        .to_string();
    let mut body = Vec::new();
    response
        .into_reader()
        .read_to_end(&mut body)
        .expect("reading the body");
    (status, content_type, content_encoding, body)
}

/// A finished study of two groups with second order (G-function), in three phase sets.
fn finished_study() -> (crate::helpers::TestApp, String, Value) {
    let app = spawn_app(&["--local-workers", "2", "--rows-per-batch", "8"]);
    let definition = json!({
        "name": "csv export", "model": {"kind": "g_function", "a": [0.0, 1.0, 4.5, 9.0],
        "groups": [[0, 1], [2, 3]]},
        "samples": 32, "phase_sets": 3, "second_order": true, "seed": 11,
    });
    let id = app.submit(&definition);
    let status = app.wait_finished(&id, Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    (app, id, definition)
}

#[test]
fn the_csv_export_reads_back_to_the_json_exports_values_and_gzip_to_the_same_bytes() {
    let (app, id, _) = finished_study();
    let url = format!("{}/v1/studies/{id}/export", app.url());
    let (status, content_type, encoding, json_body) = fetch(&url, None);
    assert_eq!((status, content_type.as_str()), (200, "application/json"));
    assert_eq!(encoding, "");
    let export: Value = serde_json::from_slice(&json_body).unwrap();
    let (status, content_type, _, csv_body) = fetch(&format!("{url}?format=csv"), None);
    assert_eq!(status, 200);
    assert!(content_type.starts_with("text/csv"), "{content_type}");
    let csv = String::from_utf8(csv_body.clone()).unwrap();

    let inputs: Vec<&str> = export["problem"]["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    let outputs: Vec<&str> = export["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut expected = vec!["phase_set", "row", "run"];
    expected.extend(&inputs);
    expected.extend(&outputs);
    assert_eq!(header, expected);

    // Every run of every phase set, in SALib's order: A, AB_1, AB_2, BA_1, BA_2, B per row.
    let labels = ["A", "AB_1", "AB_2", "BA_1", "BA_2", "B"];
    let sets = export["phase_sets"].as_array().unwrap();
    assert_eq!(sets.len(), 3);
    let mut count = 0;
    for set in sets {
        let x = set["x"].as_array().unwrap();
        assert_eq!(x.len(), 32 * labels.len());
        for (i, row) in x.iter().enumerate() {
            let line = lines.next().expect("a line per run");
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), 3 + inputs.len() + outputs.len(), "{line}");
            assert_eq!(fields[0], set["phase_set"].to_string());
            assert_eq!(fields[1], (i / labels.len()).to_string());
            assert_eq!(fields[2], labels[i % labels.len()]);
            for (c, v) in row.as_array().unwrap().iter().enumerate() {
                let back: f64 = fields[3 + c].parse().unwrap();
                assert_eq!(back.to_bits(), v.as_f64().unwrap().to_bits(), "{line}");
            }
            for (o, name) in outputs.iter().enumerate() {
                let back: f64 = fields[3 + inputs.len() + o].parse().unwrap();
                let y = set["y"][name][i].as_f64().unwrap();
                assert_eq!(back.to_bits(), y.to_bits(), "{line}");
            }
            count += 1;
        }
    }
    assert_eq!(lines.next(), None);
    assert_eq!(count, 3 * 32 * labels.len());

    // gzip, when accepted: the same bytes once decompressed, for both formats.
    for (path, plain) in [
        (url.clone(), &json_body),
        (format!("{url}?format=csv"), &csv_body),
    ] {
        let (status, _, encoding, gz) = fetch(&path, Some("br;q=0.9, gzip"));
        assert_eq!((status, encoding.as_str()), (200, "gzip"), "{path}");
        assert_eq!(&gz[..2], [0x1f, 0x8b], "a gzip member");
        let mut back = Vec::new();
        libflate::gzip::Decoder::new(&gz[..])
            .unwrap()
            .read_to_end(&mut back)
            .unwrap();
        assert_eq!(&back, plain, "{path}");
        assert!(
            gz.len() < plain.len() / 2,
            "{} of {}",
            gz.len(),
            plain.len()
        );
    }
    // q=0 refuses gzip: the plain body.
    let (_, _, encoding, body) = fetch(&url, Some("gzip;q=0"));
    assert_eq!((encoding.as_str(), &body), ("", &json_body));
}

#[test]
fn an_unknown_format_is_a_bad_parameter_naming_the_allowed_values() {
    let app = spawn_app(&[]);
    let id = app.submit(&vbi_tests::ishigami("formats", 8, 1));
    let reply = app.get(&format!("/v1/studies/{id}/export?format=xlsx"));
    assert_eq!(reply.status, 400, "{}", reply.body);
    assert_eq!(reply.content_type, "application/problem+json");
    let problem = reply.json();
    assert_eq!(problem["type"], "/problems/bad-parameter");
    assert_eq!(problem["errors"][0]["field"], "format");
    let detail = problem["detail"].as_str().unwrap();
    assert!(
        detail.contains("json") && detail.contains("csv") && detail.contains("xlsx"),
        "{detail}"
    );
}

/// `HEAD url`: status and the size the server estimates; a `Content-Length` it would claim is a
/// failure (the streamed GET has none, and a HEAD must not say another).
fn head_size(url: &str) -> (u16, Option<u64>) {
    let response = match ureq::head(url).timeout(Duration::from_secs(30)).call() {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => panic!("HEAD {url}: {e}"),
    };
    let size = response
        .header("Vbi-Export-Size-Estimate")
        .map(|v| v.parse().unwrap());
    if size.is_some() {
        assert_eq!(response.header("Content-Length"), None, "HEAD {url}");
    }
    (response.status(), size)
}

#[test]
fn exports_by_choice_keep_the_outputs_and_reduce_the_inputs_to_groups_or_none() {
    let (app, id, _) = finished_study();
    let url = format!("{}/v1/studies/{id}/export", app.url());
    let all: Value = serde_json::from_slice(&fetch(&url, None).3).unwrap();
    // `inputs=all` is the default, byte for byte.
    assert_eq!(
        fetch(&format!("{url}?inputs=all"), None).3,
        fetch(&url, None).3
    );
    let problem = &all["problem"];
    let group_of: Vec<&str> = problem["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g.as_str().unwrap())
        .collect();
    let mut groups: Vec<&str> = Vec::new();
    for g in &group_of {
        if !groups.contains(g) {
            groups.push(g);
        }
    }
    assert_eq!(groups, ["g1", "g2"]);
    for (choice, columns) in [("groups", groups.clone()), ("none", vec![])] {
        let body = fetch(&format!("{url}?inputs={choice}"), None).3;
        let export: Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(export["inputs"], choice);
        assert_eq!(export["x_columns"], serde_json::json!(columns));
        // The whole problem, so SALib's analyze reads the outputs as it reads the full export.
        assert_eq!(&export["problem"], problem);
        assert_eq!(export["outputs"], all["outputs"]);
        let sets = export["phase_sets"].as_array().unwrap();
        assert_eq!(sets.len(), 3);
        for (set, full) in sets.iter().zip(all["phase_sets"].as_array().unwrap()) {
            assert_eq!(set["y"], full["y"], "the outputs are the same");
            assert_eq!(set["phases"], full["phases"]);
            let x = set["x"].as_array().unwrap();
            if columns.is_empty() {
                assert!(x.is_empty(), "no inputs: no rows of X");
                continue;
            }
            let full_x = full["x"].as_array().unwrap();
            assert_eq!(x.len(), full_x.len());
            for (row, full_row) in x.iter().zip(full_x) {
                // Each group's column: the mean of its members' columns of the full export.
                for (c, name) in columns.iter().enumerate() {
                    let members: Vec<f64> = group_of
                        .iter()
                        .zip(full_row.as_array().unwrap())
                        .filter(|(g, _)| *g == name)
                        .map(|(_, v)| v.as_f64().unwrap())
                        .collect();
                    let mean = members.iter().sum::<f64>() / members.len() as f64;
                    assert_eq!(row[c].as_f64().unwrap(), mean, "{name}");
                }
            }
        }
        // The CSV: the chosen columns, then the outputs, as many lines as runs.
        let csv =
            String::from_utf8(fetch(&format!("{url}?format=csv&inputs={choice}"), None).3).unwrap();
        let mut header = vec!["phase_set", "row", "run"];
        header.extend(&columns);
        header.extend(["y"]);
        assert_eq!(csv.lines().next().unwrap(), header.join(","));
        assert_eq!(csv.lines().count(), 1 + 3 * 32 * 6);
        let first: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
        let y0 = all["phase_sets"][0]["y"]["y"][0].as_f64().unwrap();
        assert_eq!(first.last().unwrap().parse::<f64>().unwrap(), y0);
    }
}

#[test]
fn head_says_each_exports_size_before_it_is_downloaded() {
    let (app, id, _) = finished_study();
    let url = format!("{}/v1/studies/{id}/export", app.url());
    let mut sizes = Vec::new();
    for format in ["json", "csv"] {
        for inputs in ["all", "groups", "none"] {
            let path = format!("{url}?format={format}&inputs={inputs}");
            let (status, estimate) = head_size(&path);
            assert_eq!(status, 200, "{path}");
            let estimate = estimate.expect("Vbi-Export-Size-Estimate") as f64;
            let actual = fetch(&path, None).3.len() as f64;
            // Three phase sets laid out alike: their numbers differ in length by a few digits.
            assert!(
                (estimate - actual).abs() <= 0.02 * actual,
                "{path}: estimated {estimate}, {actual} bytes"
            );
            sizes.push(actual);
        }
    }
    // Fewer inputs, fewer bytes, in both formats.
    assert!(sizes[0] > sizes[1] && sizes[1] > sizes[2], "{sizes:?}");
    assert!(sizes[3] > sizes[4] && sizes[4] > sizes[5], "{sizes:?}");
}

#[test]
fn an_unknown_choice_of_inputs_is_a_bad_parameter_naming_it() {
    let app = spawn_app(&[]);
    let id = app.submit(&vbi_tests::ishigami("inputs", 8, 1));
    let reply = app.get(&format!("/v1/studies/{id}/export?inputs=some"));
    assert_eq!(reply.status, 400, "{}", reply.body);
    assert_eq!(reply.content_type, "application/problem+json");
    let problem = reply.json();
    assert_eq!(problem["errors"][0]["field"], "inputs");
    let detail = problem["detail"].as_str().unwrap();
    for word in ["all", "groups", "none", "some"] {
        assert!(detail.contains(word), "{detail}");
    }
    let (status, size) = head_size(&format!("{}/v1/studies/{id}/export?inputs=", app.url()));
    assert_eq!((status, size), (400, None));
}
