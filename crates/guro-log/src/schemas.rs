//! JSON schemas of the log's channels (Foxglove's schemas, abridged to the fields written).

use serde_json::{Value, json};

fn num() -> Value {
    json!({ "type": "number" })
}
fn vec3() -> Value {
    json!({ "type": "object", "properties": { "x": num(), "y": num(), "z": num() } })
}
fn quat() -> Value {
    json!({ "type": "object", "properties": { "x": num(), "y": num(), "z": num(), "w": num() } })
}
fn time() -> Value {
    json!({ "type": "object", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } })
}
fn arr(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}
fn pose() -> Value {
    json!({ "type": "object", "properties": { "position": vec3(), "orientation": quat() } })
}
fn color() -> Value {
    json!({ "type": "object", "properties": { "r": num(), "g": num(), "b": num(), "a": num() } })
}

/// A permissive object schema titled `title`.
#[must_use]
pub fn object(title: &str) -> Value {
    json!({ "title": title, "type": "object" })
}

/// `guro.SimState`.
#[must_use]
pub fn sim_state() -> Value {
    json!({
        "title": "guro.SimState",
        "description": "Full MuJoCo state before a control step and the control applied during it",
        "type": "object",
        "properties": {
            "time": num(), "state": arr(num()), "qpos": arr(num()), "qvel": arr(num()), "ctrl": arr(num()),
        }
    })
}

/// `foxglove.FrameTransforms`.
#[must_use]
pub fn frame_transforms() -> Value {
    json!({
        "title": "foxglove.FrameTransforms",
        "type": "object",
        "properties": { "transforms": arr(json!({
            "type": "object",
            "properties": {
                "timestamp": time(), "parent_frame_id": { "type": "string" }, "child_frame_id": { "type": "string" },
                "translation": vec3(), "rotation": quat(),
            }
        })) }
    })
}

/// `foxglove.SceneUpdate`.
#[must_use]
pub fn scene_update() -> Value {
    let prim = |extra: Value| {
        let mut p = json!({ "pose": pose(), "color": color() });
        if let (Value::Object(a), Value::Object(b)) = (&mut p, extra) {
            a.extend(b);
        }
        json!({ "type": "object", "properties": p })
    };
    json!({
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": arr(json!({ "type": "object" })),
            "entities": arr(json!({
                "type": "object",
                "properties": {
                    "timestamp": time(), "frame_id": { "type": "string" }, "id": { "type": "string" },
                    "lifetime": time(), "frame_locked": { "type": "boolean" },
                    "metadata": arr(json!({ "type": "object" })),
                    "arrows": arr(json!({ "type": "object" })),
                    "cubes": arr(prim(json!({ "size": vec3() }))),
                    "spheres": arr(prim(json!({ "size": vec3() }))),
                    "cylinders": arr(prim(json!({ "size": vec3(), "bottom_scale": num(), "top_scale": num() }))),
                    "lines": arr(json!({ "type": "object", "properties": {
                        "type": { "type": "integer" }, "pose": pose(), "thickness": num(),
                        "scale_invariant": { "type": "boolean" }, "points": arr(vec3()), "color": color(),
                        "colors": arr(color()), "indices": arr(json!({ "type": "integer" })) } })),
                    "triangles": arr(json!({ "type": "object", "properties": {
                        "pose": pose(), "points": arr(vec3()), "color": color(), "colors": arr(color()),
                        "indices": arr(json!({ "type": "integer" })) } })),
                    "texts": arr(json!({ "type": "object" })),
                    "models": arr(json!({ "type": "object" })),
                }
            }))
        }
    })
}

/// `foxglove.Log`.
#[must_use]
pub fn log() -> Value {
    json!({
        "title": "foxglove.Log",
        "type": "object",
        "properties": {
            "timestamp": time(), "level": { "type": "integer" }, "message": { "type": "string" },
            "name": { "type": "string" }, "file": { "type": "string" }, "line": { "type": "integer" },
        }
    })
}
