//! The documents that describe the API: `/openapi.json` valid under `openapi-spec-validator`
//! (PyPI) and true to what the server does, `/docs` rendering it from the binary alone, the JSON
//! Schemas of the study and scenario documents equal to the committed files and agreeing with
//! the parser (the examples pass them, bad documents do not), and a page per problem type.

use crate::helpers::spawn_app;
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use vbi_shared::study::{MAX_NAME_CHARS, MAX_PHASE_SETS, MAX_RESAMPLES, MAX_SAMPLES};
use vbi_shared::study::{MIN_RESAMPLES, MIN_SAMPLES};
use vbi_tests::Api;

/// Whether `program` runs; when it does not, fails in CI (`CI=true`, where `.ci/test` installs
/// it) and otherwise says loudly that the test is skipped.
fn available(program: &str, args: &[&str], install: &str) -> bool {
    if Command::new(program)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success())
    {
        return true;
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{program} is required in CI: run .ci/test, which installs it ({install})"
    );
    eprintln!("SKIPPED: {program} is not installed ({install})");
    false
}

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Writes `text` to a fresh file in `dir` and returns its path.
fn file_in(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::File::create(&path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .expect("writing a temporary file");
    path
}

#[test]
fn openapi_is_valid_under_openapi_spec_validator() {
    let server = spawn_app(&[]);
    let reply = server.get("/openapi.json");
    assert_eq!(reply.status, 200);
    let doc = reply.json();
    assert_eq!(doc["openapi"], "3.1.0");
    if !available(
        "openapi-spec-validator",
        &["--version"],
        "pip install openapi-spec-validator",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = file_in(&dir, "openapi.json", &reply.body);
    let out = Command::new("openapi-spec-validator")
        .args(["--schema", "3.1"])
        .arg(&path)
        .output()
        .expect("running openapi-spec-validator");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && text.contains("OK"),
        "openapi-spec-validator: {text}"
    );
}

#[test]
fn openapi_says_what_the_server_does() {
    let server = spawn_app(&[]);
    let doc = server.get("/openapi.json").json();
    let simulate = &doc["paths"]["/v1/simulations"]["post"];
    let history = simulate["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "history")
        .expect("history is documented");
    assert_eq!(history["in"], "query");
    assert_eq!(history["schema"]["type"], "boolean");
    let list = doc["paths"]["/v1/studies"]["get"]["parameters"]
        .as_array()
        .unwrap();
    let page_size = list.iter().find(|p| p["name"] == "page_size").unwrap();
    assert_eq!(page_size["in"], "query");
    assert_eq!(page_size["schema"]["type"], "integer");
    assert_eq!(
        (
            page_size["schema"]["minimum"].clone(),
            page_size["schema"]["maximum"].clone()
        ),
        (json!(1), json!(500))
    );
    // Every document has a schema of its own, not a bare object.
    let body =
        |op: &Value| op["requestBody"]["content"]["application/json"]["schema"]["$ref"].clone();
    let answer = |op: &Value, status: &str| {
        op["responses"][status]["content"]["application/json"]["schema"]["$ref"].clone()
    };
    let schemas = "#/components/schemas/";
    assert_eq!(
        body(&doc["paths"]["/v1/studies"]["post"]),
        json!(format!("{schemas}StudyDefinition"))
    );
    assert_eq!(
        body(simulate),
        json!(format!("{schemas}SimulationScenario"))
    );
    let results = &doc["paths"]["/v1/studies/{id}/results"]["get"];
    assert_eq!(
        answer(results, "200"),
        json!(format!("{schemas}ResultsDocument"))
    );
    let export = &doc["paths"]["/v1/studies/{id}/export"]["get"];
    assert_eq!(
        answer(export, "200"),
        json!(format!("{schemas}SalibExport"))
    );
    let components = &doc["components"]["schemas"];
    let model = components["ModelDefinition"]["oneOf"].as_array().unwrap();
    let kinds: Vec<&Value> = model
        .iter()
        .map(|m| &m["properties"]["kind"]["enum"][0])
        .collect();
    assert_eq!(
        kinds,
        [
            &json!("vbi"),
            &json!("ishigami"),
            &json!("g_function"),
            &json!("speed_sweep")
        ]
    );
    assert_eq!(
        components["Lease"]["properties"]["definition"]["$ref"],
        json!(format!("{schemas}StudyDefinition"))
    );
    assert_eq!(
        components["Lease"]["properties"]["spec"]["$ref"],
        json!(format!("{schemas}BatchSpec"))
    );
    assert_eq!(
        components["Problem"]["properties"]["errors"]["items"]["$ref"],
        json!(format!("{schemas}FieldError"))
    );
    // The bounds written as literals in the schema attributes are the parser's constants.
    let study = &components["StudyDefinition"]["properties"];
    assert_eq!(study["samples"]["minimum"], json!(MIN_SAMPLES));
    assert_eq!(study["samples"]["maximum"], json!(MAX_SAMPLES));
    assert_eq!(study["phase_sets"]["maximum"], json!(MAX_PHASE_SETS));
    assert_eq!(study["resamples"]["minimum"], json!(MIN_RESAMPLES));
    assert_eq!(study["resamples"]["maximum"], json!(MAX_RESAMPLES));
    assert_eq!(study["name"]["maxLength"], json!(MAX_NAME_CHARS));
    // The Problem `type` the schema names is one the server sends, and its page resolves.
    let described = components["Problem"]["properties"]["type"]["description"]
        .as_str()
        .unwrap();
    let reply = server.post(
        "/v1/studies",
        r#"{"name": "x", "model": {"kind": "ishigami"}}"#,
        None,
    );
    let kind = reply.json()["type"].as_str().unwrap().to_string();
    assert_eq!(kind, "/problems/invalid-document");
    assert!(described.contains(&kind), "{described}");
    let page = server.get(&kind);
    assert_eq!(page.status, 200);
    assert!(
        page.content_type.starts_with("text/html"),
        "{}",
        page.content_type
    );
    assert!(
        page.body.contains("Invalid document") && page.body.contains("errors"),
        "{}",
        page.body
    );
    assert_eq!(server.get("/problems/no-such-kind").status, 404);
}

#[test]
fn docs_page_renders_the_spec_from_the_binary_alone() {
    let server = spawn_app(&[]);
    let reply = server.get("/docs");
    assert_eq!(reply.status, 200);
    assert!(
        reply.content_type.starts_with("text/html"),
        "{}",
        reply.content_type
    );
    let page = &reply.body;
    assert!(
        page.contains("fetch(\"/openapi.json\")"),
        "the page draws the served spec"
    );
    // Nothing is loaded from elsewhere: no external script, style, font or image.
    for outside in ["http://", "https://", "//cdn", "src=\"", "<link"] {
        assert!(!page.contains(outside), "the page loads {outside:?}");
    }
    // What it links to is served.
    for link in [
        "/openapi.json",
        "/v1/schemas/study.json",
        "/v1/schemas/scenario.json",
    ] {
        assert!(page.contains(&format!("href=\"{link}\"")), "{link}");
        assert_eq!(server.get(link).status, 200, "{link}");
    }
}

/// The committed JSON Schema of `name` (`study`, `scenario`) against the served one; with
/// `VBI_WRITE_SCHEMAS=1` the served one is written over the committed file instead.
fn committed_schema_matches(server: &impl Api, name: &str) {
    let reply = server.get(&format!("/v1/schemas/{name}.json"));
    assert_eq!(reply.status, 200);
    assert_eq!(reply.content_type, "application/schema+json");
    let path = repository().join(format!("docs/schemas/{name}.schema.json"));
    if std::env::var("VBI_WRITE_SCHEMAS").as_deref() == Ok("1") {
        std::fs::write(&path, &reply.body).expect("writing the schema");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == reply.body,
        "{} differs from GET /v1/schemas/{name}.json; regenerate it with \
         `VBI_WRITE_SCHEMAS=1 cargo test -p vbi-server --test api openapi::` and commit it",
        path.display()
    );
}

#[test]
fn committed_json_schemas_are_the_served_ones() {
    let server = spawn_app(&[]);
    committed_schema_matches(&server, "study");
    committed_schema_matches(&server, "scenario");
    assert_eq!(server.get("/v1/schemas/other.json").status, 404);
}

#[test]
fn examples_pass_the_json_schemas_and_bad_documents_fail_them() {
    if !available(
        "python3",
        &["-c", "import jsonschema"],
        "pip install openapi-spec-validator, which brings jsonschema",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut cases = Vec::new();
    let examples = repository().join("examples");
    for entry in std::fs::read_dir(&examples).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let doc: Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            let schema = if doc.get("model").is_some() {
                "study"
            } else {
                "scenario"
            };
            cases.push(json!({"name": path.display().to_string(), "schema": schema, "doc": doc, "valid": true}));
        }
    }
    assert!(cases.len() >= 5, "the examples were found");
    let ishigami = vbi_tests::ishigami("bad", 8, 1);
    let mut bad = |name: &str, schema: &str, doc: Value| {
        cases.push(json!({"name": name, "schema": schema, "doc": doc, "valid": false}));
    };
    let mut wrong_type = ishigami.clone();
    wrong_type["samples"] = json!("many");
    bad("samples as a string", "study", wrong_type);
    let mut unknown = ishigami.clone();
    unknown["sample"] = json!(8);
    bad("an unknown field", "study", unknown);
    let mut kind = ishigami.clone();
    kind["model"]["kind"] = json!("monte_carlo");
    bad("an unknown model kind", "study", kind);
    bad(
        "a span over its bound",
        "scenario",
        json!({"speed": 20.0, "bridge": {"span": 900.0}}),
    );
    bad("no speed", "scenario", json!({"bridge": {"span": 30.0}}));
    bad(
        "an unknown vehicle kind",
        "scenario",
        json!({"speed": 20.0, "vehicle": {"kind": "bus"}}),
    );
    bad(
        "a road with class and profile",
        "scenario",
        json!({"speed": 20.0, "road": {"class": "A", "profile": {"x": [0.0], "r": [0.0]}}}),
    );
    let server = spawn_app(&[]);
    let study = file_in(
        &dir,
        "study.json",
        &server.get("/v1/schemas/study.json").body,
    );
    let scenario = file_in(
        &dir,
        "scenario.json",
        &server.get("/v1/schemas/scenario.json").body,
    );
    let cases = file_in(&dir, "cases.json", &Value::Array(cases).to_string());
    let script = r#"
import json, sys, jsonschema
schemas = {name: json.load(open(path)) for name, path in (("study", sys.argv[1]), ("scenario", sys.argv[2]))}
for s in schemas.values():
    jsonschema.Draft202012Validator.check_schema(s)
wrong = []
for case in json.load(open(sys.argv[3])):
    errors = list(jsonschema.Draft202012Validator(schemas[case["schema"]]).iter_errors(case["doc"]))
    if bool(errors) == case["valid"]:
        wrong.append(f'{case["name"]}: expected {"valid" if case["valid"] else "invalid"}, '
                     f'got {[e.message[:120] for e in errors[:2]]}')
print("\n".join(wrong) if wrong else "all cases as expected")
sys.exit(1 if wrong else 0)
"#;
    let out = Command::new("python3")
        .args(["-c", script])
        .args([&study, &scenario, &cases])
        .output()
        .expect("running python3");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_server_refuses_what_the_schema_refuses() {
    // The negative cases above, through the parser: each is a 422 naming its field.
    let server = spawn_app(&[]);
    let mut doc = vbi_tests::ishigami("bad", 8, 1);
    doc["samples"] = json!("many");
    let reply = server.post("/v1/studies", &doc.to_string(), None);
    assert_eq!(reply.status, 422, "{}", reply.body);
    assert_eq!(reply.json()["errors"][0]["field"], "samples");
    // Every bad field of the object at once, each in words.
    let mut doc = vbi_tests::ishigami("bad", 8, 1);
    doc["samples"] = json!("many");
    doc["sampel"] = json!(8);
    doc["second_order"] = json!("yes");
    let reply = server.post("/v1/studies", &doc.to_string(), None);
    assert_eq!(reply.status, 422, "{}", reply.body);
    let problem = reply.json();
    let mut errors: Vec<(String, String)> = problem["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["field"].as_str().unwrap().into(),
                e["message"].as_str().unwrap().into(),
            )
        })
        .collect();
    errors.sort();
    assert_eq!(errors.len(), 3, "{errors:?}");
    assert_eq!(errors[0].0, "sampel");
    assert!(
        errors[0]
            .1
            .starts_with("unknown field `sampel`: the fields here are name, model, samples"),
        "{}",
        errors[0].1
    );
    assert_eq!(
        errors[1],
        (
            "samples".into(),
            "must be an integer in [0, 4294967295], got the string \"many\"".into()
        )
    );
    assert_eq!(
        errors[2],
        (
            "second_order".into(),
            "must be true or false, got the string \"yes\"".into()
        )
    );
    let reply = server.post(
        "/v1/simulations",
        &json!({"speed": 20.0, "bridge": {"span": 900.0}}).to_string(),
        None,
    );
    assert_eq!(reply.status, 422, "{}", reply.body);
    assert_eq!(reply.json()["errors"][0]["field"], "bridge.span");
}

#[test]
fn real_answers_match_their_documented_schemas() {
    if !available(
        "python3",
        &["-c", "import jsonschema"],
        "pip install openapi-spec-validator, which brings jsonschema",
    ) {
        return;
    }
    let server = spawn_app(&["--local-workers", "1"]);
    let doc = server.get("/openapi.json").json();
    let id = server.submit(&vbi_tests::ishigami("documented", 16, 2));
    let done = server.wait_finished(&id, std::time::Duration::from_secs(60));
    assert_eq!(done["state"], "succeeded", "{done}");
    let scenario =
        std::fs::read_to_string(repository().join("examples/scenario-pirton-lane.json")).unwrap();
    let simulated = server.post("/v1/simulations", &scenario, None);
    assert_eq!(simulated.status, 200, "{}", simulated.body);
    let simulate_schema = doc["paths"]["/v1/simulations"]["post"]["responses"]["200"]["content"]
        ["application/json"]["schema"]
        .clone();
    let component = |name: &str| json!({"$ref": format!("#/components/schemas/{name}")});
    let cases = json!([
        {"name": "study", "schema": component("StudyStatus"), "doc": done},
        {"name": "list", "schema": component("StudyList"), "doc": server.get("/v1/studies?view=full").json()},
        {"name": "results", "schema": component("ResultsDocument"), "doc": server.results(&id)},
        {"name": "export", "schema": component("SalibExport"), "doc": server.get(&format!("/v1/studies/{id}/export")).json()},
        {"name": "workers", "schema": component("WorkerList"), "doc": server.get("/v1/workers").json()},
        {"name": "simulation", "schema": simulate_schema, "doc": simulated.json()},
        {"name": "problem", "schema": component("Problem"), "doc": server.get("/v1/studies/nope").json()},
    ]);
    let dir = tempfile::tempdir().unwrap();
    let spec = file_in(&dir, "openapi.json", &doc.to_string());
    let cases = file_in(&dir, "cases.json", &cases.to_string());
    let script = r#"
import json, sys, jsonschema
components = json.load(open(sys.argv[1]))["components"]
wrong = []
for case in json.load(open(sys.argv[2])):
    schema = dict(case["schema"], components=components)
    errors = list(jsonschema.Draft202012Validator(schema).iter_errors(case["doc"]))
    wrong += [f'{case["name"]}: {list(e.absolute_path)}: {e.message[:200]}' for e in errors[:3]]
print("\n".join(wrong) if wrong else "every answer matches its schema")
sys.exit(1 if wrong else 0)
"#;
    let out = Command::new("python3")
        .args(["-c", script])
        .args([&spec, &cases])
        .output()
        .expect("running python3");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
