use accelscope_engine::scene::nff::load_nff;
use accelscope_engine::schemes::*;
use accelscope_engine::spd::spd_rays;
use accelscope_engine::spd::RayRole;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = load_nff(std::path::Path::new(&args[1])).unwrap();
    for depth in 4..=7u32 {
        let cfg = SchemeConfig::Octree(OctreeConfig {
            max_depth: depth,
            leaf_size: 1,
            ..Default::default()
        });
        let acc = Accel::build(&scene, &cfg, &BuildOptions::default()).unwrap();
        let r = spd_rays(&scene, &acc, false).unwrap();
        // [role][hit]: (rays, tests, leaves)
        let mut t = [[(0u64, 0u64, 0u64); 2]; 3];
        for (_, role, o) in &r.rays {
            let k = match role {
                RayRole::Eye => 0,
                RayRole::Shadow => 1,
                RayRole::Secondary => 2,
            };
            let h = o.hit.is_some() as usize;
            t[k][h].0 += 1;
            t[k][h].1 += o.counters.n_i as u64;
            t[k][h].2 += o.counters.n_s as u64;
        }
        let all: u64 = t.iter().flatten().map(|x| x.1).sum();
        let rays: u64 = t.iter().flatten().map(|x| x.0).sum();
        let hits: u64 = t.iter().map(|x| x[1].0).sum();
        println!(
            "depth {depth}: N_IT/all {:.3}  /hits {:.3}  eye {:?} shadow {:?} sec {:?}",
            all as f64 / rays as f64,
            all as f64 / hits as f64,
            t[0],
            t[1],
            t[2]
        );
    }
}
