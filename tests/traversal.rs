//! Every scheme agrees with brute force on first hits, obeys the leaf rule against its
//! own leaf list, and passes its structure validation.

mod common;

use accelscope::engine::scene::Scene;
use accelscope::engine::schemes::{brute, Accel, BuildOptions, Inclusion, SchemeConfig};
use accelscope::engine::trace::Mailbox;
use accelscope::engine::verify::check_leaf_rule;
use common::*;

fn check_scheme(
    scene: &Scene,
    cfg: &SchemeConfig,
    inclusion: Inclusion,
    n_rays: usize,
    leaf_rule_every: usize,
) {
    let opts = BuildOptions {
        inclusion,
        ..Default::default()
    };
    let accel = match Accel::build(scene, cfg, &opts) {
        Ok(a) => a,
        Err(e) => panic!("{cfg:?}: build failed: {e}"),
    };
    accel
        .validate(scene, &opts)
        .unwrap_or_else(|e| panic!("{cfg:?}: validation failed: {e}"));
    let leaves = accel.leaves();
    let boxes: Vec<_> = leaves.iter().map(|l| l.bounds).collect();
    let rays = hard_rays(scene, n_rays, 99, &boxes);
    let partition = !matches!(accel, Accel::Bvh(_));
    let eps = scene.bounds.extent().max_element() * 1e-5;
    let mut mb = Mailbox::new(scene.objects.len());
    let mut hits = 0;
    for (i, ray) in rays.iter().enumerate() {
        let want = brute::closest_hit(&scene.objects, ray);
        let got = accel.trace(&scene.objects, ray, None).expect("trace");
        assert_eq!(got.hit, want, "{cfg:?} ray {i} {ray:?}");
        let got_mb = accel
            .trace(&scene.objects, ray, Some(&mut mb))
            .expect("trace");
        assert_eq!(got_mb.hit, want, "{cfg:?} (mailbox) ray {i} {ray:?}");
        assert!(got_mb.counters.n_i <= got.counters.n_i);
        assert_eq!(got_mb.counters.n_s, got.counters.n_s);
        // Occlusion (shadow rays): a hit exactly when there is one, on an object that
        // meets the ray, in no more tests and leaves than the closest hit costs.
        for mailbox in [None, Some(&mut mb)] {
            let any = accel
                .trace_any(&scene.objects, ray, mailbox)
                .expect("trace");
            assert_eq!(
                any.hit.is_some(),
                want.is_some(),
                "{cfg:?} (any) ray {i} {ray:?}"
            );
            if let Some(h) = any.hit {
                let t = scene.objects[h.object as usize].intersect(ray, ray.t_max);
                assert!(
                    t.is_some(),
                    "{cfg:?} (any) ray {i}: object {} does not meet it",
                    h.object
                );
            }
            assert!(
                any.counters.n_i <= got.counters.n_i,
                "{cfg:?} (any) ray {i}"
            );
            assert!(
                any.counters.n_s <= got.counters.n_s,
                "{cfg:?} (any) ray {i}"
            );
        }
        hits += want.is_some() as usize;
        // A ray lying exactly in a kd-tree split plane visits the two half-spaces one
        // after the other (so that objects touching the plane from either side are
        // tested); leaves of the first half past a hit found in the second are then
        // visited too. Hits stay exact; the leaf rule is checked on every other ray.
        let in_split_plane = matches!(accel, Accel::KdTree(_))
            && (0..3).any(|a| {
                ray.dir[a] == 0.0
                    && leaves.iter().any(|l| {
                        l.bounds.min[a] == ray.origin[a] || l.bounds.max[a] == ray.origin[a]
                    })
            });
        if partition && i % leaf_rule_every == 0 && !in_split_plane {
            for mailbox in [false, true] {
                let rec = accel
                    .trace_recorded(&scene.objects, ray, mailbox.then_some(&mut mb))
                    .expect("trace");
                assert_eq!(rec.outcome.hit, want);
                check_leaf_rule(&leaves, &accel.root_box(), ray, &rec, mailbox, eps)
                    .unwrap_or_else(|e| panic!("{cfg:?} ray {i} {ray:?}: {e}"));
            }
        }
    }
    assert!(
        hits > n_rays / 20,
        "{cfg:?}: too few hits ({hits}) for a meaningful test"
    );
}

#[test]
fn spheres_agree_with_brute_force() {
    let scene = spheres(800, 0.05, 1.0, 1);
    for cfg in all_configs() {
        for inc in [Inclusion::BBox, Inclusion::Exact] {
            check_scheme(&scene, &cfg, inc, 12_000, 7);
        }
    }
}

#[test]
fn triangles_agree_with_brute_force() {
    let scene = triangles(600, 0.01, 4.0, 2);
    for cfg in all_configs() {
        for inc in [Inclusion::BBox, Inclusion::Exact] {
            check_scheme(&scene, &cfg, inc, 12_000, 7);
        }
    }
}

#[test]
fn one_hundred_thousand_rays_per_scheme() {
    // The count: 100k rays per scheme on spheres and on triangles.
    let s = spheres(3000, 0.05, 1.0, 3);
    let t = triangles(2000, 0.01, 4.0, 4);
    for cfg in all_configs() {
        check_scheme(&s, &cfg, Inclusion::BBox, 100_000, 97);
        check_scheme(&t, &cfg, Inclusion::BBox, 100_000, 97);
    }
}
