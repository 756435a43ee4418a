//! The model's geoms as a Foxglove `SceneUpdate`.

use std::collections::BTreeMap;

use guro_sim::mujoco_rs::prelude::*;
use serde_json::{Value, json};

use crate::writer::time_json;

/// The model's geoms as Foxglove scene entities: one entity per body, frame-locked to the
/// body's frame; the heightfield as a triangle list (every second vertex).
pub(crate) fn scene_entities(model: &MjModel, body_names: &[String]) -> Vec<Value> {
    let ngeom = model.ngeom() as usize;
    let gtype = model.geom_type();
    let gsize = model.geom_size();
    let gpos = model.geom_pos();
    let gquat = model.geom_quat();
    let gbody = model.geom_bodyid();
    let grgba = model.geom_rgba();
    let mut per_body: BTreeMap<usize, Value> = BTreeMap::new();
    for g in 0..ngeom {
        let b = gbody[g] as usize;
        let entity = per_body.entry(b).or_insert_with(|| {
            json!({
                "timestamp": time_json(0),
                "frame_id": body_names[b],
                "id": format!("body/{}", body_names[b]),
                "lifetime": time_json(0),
                "frame_locked": true,
                "metadata": [],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
                "triangles": [], "texts": [], "models": [],
            })
        });
        let (p, q, s, c) = (gpos[g], gquat[g], gsize[g], grgba[g]);
        let pose = json!({
            "position": { "x": p[0], "y": p[1], "z": p[2] },
            "orientation": { "x": q[1], "y": q[2], "z": q[3], "w": q[0] },
        });
        let color = json!({ "r": c[0], "g": c[1], "b": c[2], "a": c[3] });
        let push = |key: &str, v: Value, e: &mut Value| {
            if let Some(a) = e[key].as_array_mut() {
                a.push(v);
            }
        };
        match gtype[g] {
            MjtGeomBase::mjGEOM_BOX => push(
                "cubes",
                json!({ "pose": pose, "size": { "x": 2.0 * s[0], "y": 2.0 * s[1], "z": 2.0 * s[2] }, "color": color }),
                entity,
            ),
            MjtGeomBase::mjGEOM_PLANE => {
                let (sx, sy) = (if s[0] > 0.0 { 2.0 * s[0] } else { 40.0 }, if s[1] > 0.0 { 2.0 * s[1] } else { 40.0 });
                push(
                    "cubes",
                    json!({ "pose": pose, "size": { "x": sx, "y": sy, "z": 0.001 }, "color": color }),
                    entity,
                );
            }
            MjtGeomBase::mjGEOM_SPHERE => push(
                "spheres",
                json!({ "pose": pose, "size": { "x": 2.0 * s[0], "y": 2.0 * s[0], "z": 2.0 * s[0] }, "color": color }),
                entity,
            ),
            MjtGeomBase::mjGEOM_CYLINDER | MjtGeomBase::mjGEOM_CAPSULE => {
                let len = 2.0 * s[1] + if gtype[g] == MjtGeomBase::mjGEOM_CAPSULE { 2.0 * s[0] } else { 0.0 };
                push(
                    "cylinders",
                    json!({ "pose": pose, "size": { "x": 2.0 * s[0], "y": 2.0 * s[0], "z": len },
                            "bottom_scale": 1.0, "top_scale": 1.0, "color": color }),
                    entity,
                );
            }
            MjtGeomBase::mjGEOM_HFIELD => {
                if let Some(tri) = hfield_triangles(model, g, &pose, &color) {
                    push("triangles", tri, entity);
                }
            }
            _ => {}
        }
    }
    per_body.into_values().collect()
}

fn hfield_triangles(model: &MjModel, g: usize, pose: &Value, color: &Value) -> Option<Value> {
    let h = usize::try_from(model.geom_dataid()[g]).ok()?;
    let nrow = model.hfield_nrow()[h] as usize;
    let ncol = model.hfield_ncol()[h] as usize;
    let size = model.hfield_size()[h];
    let adr = model.hfield_adr()[h] as usize;
    let data = &model.hfield_data()[adr..adr + nrow * ncol];
    const STRIDE: usize = 2;
    let vx = |c: usize| -size[0] + 2.0 * size[0] * c as f64 / (ncol - 1) as f64;
    let vy = |r: usize| -size[1] + 2.0 * size[1] * r as f64 / (nrow - 1) as f64;
    let vz = |r: usize, c: usize| f64::from(data[r * ncol + c]) * size[2];
    let pt = |r: usize, c: usize| json!({ "x": vx(c), "y": vy(r), "z": vz(r, c) });
    let mut points = Vec::new();
    let mut r = 0;
    while r + STRIDE < nrow {
        let mut c = 0;
        while c + STRIDE < ncol {
            let (r1, c1) = (r + STRIDE, c + STRIDE);
            points.extend([pt(r, c), pt(r, c1), pt(r1, c1), pt(r, c), pt(r1, c1), pt(r1, c)]);
            c += STRIDE;
        }
        r += STRIDE;
    }
    Some(json!({ "pose": pose, "points": points, "color": color, "colors": [], "indices": [] }))
}
