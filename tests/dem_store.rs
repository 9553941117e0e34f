//! The particle store: capacity, validation, insertion mid-run, exit bookkeeping.
//! Kind of evidence: **behaviour** (exact outcomes; no tolerances except where stated).

use debrisflow_kernel::dem::{
    ContactList, Dem, DemLayout, DemParams, NewParticle, ParticleState, Stiffness, DEFAULT_CONTACTS,
};
use debrisflow_kernel::Error;
use debrisflow_suite::dem_scenes::{DemBuffers, FlatPlane, UniformFlow};

fn params() -> DemParams<f64> {
    DemParams::new(Stiffness::ContactDuration { t_c: 1e-3 }, 0.5)
}

fn ball(x: f64, y: f64, z: f64, v: [f64; 3]) -> NewParticle<f64> {
    NewParticle {
        position: [x, y, z],
        velocity: v,
        radius: 0.01,
        density: 2500.0,
        element_hint: 0,
    }
}

/// Inserting beyond capacity fails with `CapacityExceeded` and changes nothing; particles
/// can be added between fluid steps and are simulated from then on.
#[test]
fn capacity_and_mid_run_insertion() {
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(3, 16));
    let mut dem: Dem<'_, f64, 16> = buf.dem(params()).unwrap();
    let plane = FlatPlane::new(0.0, 10.0);
    let dry = UniformFlow::dry();
    dem.insert(&plane, ball(0.0, 0.0, 1.0, [0.0; 3])).unwrap();
    dem.advance(&plane, &dry, 0.0, 0.01).unwrap();
    dem.insert(&plane, ball(1.0, 0.0, 1.0, [0.0; 3])).unwrap();
    dem.insert(&plane, ball(2.0, 0.0, 1.0, [0.0; 3])).unwrap();
    let before = dem.digest();
    assert_eq!(
        dem.insert(&plane, ball(3.0, 0.0, 1.0, [0.0; 3])),
        Err(Error::CapacityExceeded {
            what: "particles",
            capacity: 3
        })
    );
    assert_eq!(dem.len(), 3);
    assert_eq!(dem.digest(), before);
    dem.advance(&plane, &dry, 0.01, 0.01).unwrap();
    // The late particles fell for 0.01 s, the first for 0.02 s (free fall, semi-implicit
    // Euler): v = −g t exactly up to round-off.
    let vz = |i| dem.velocity(i).unwrap()[2];
    assert!((vz(0) + 9.81 * 0.02).abs() < 1e-12);
    assert!((vz(1) + 9.81 * 0.01).abs() < 1e-12);
}

/// Bad particles are refused with the index they would have had and the reason.
#[test]
fn invalid_particles_are_refused() {
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(3, 16));
    let mut dem: Dem<'_, f64, 16> = buf.dem(params()).unwrap();
    let plane = FlatPlane::new(0.0, 10.0);
    let mut p = ball(0.0, 0.0, 1.0, [0.0; 3]);
    p.radius = -1.0;
    assert!(matches!(
        dem.insert(&plane, p),
        Err(Error::BadParticle { particle: 0, .. })
    ));
    let mut p = ball(0.0, 0.0, 1.0, [0.0; 3]);
    p.position[1] = f64::NAN;
    assert!(matches!(
        dem.insert(&plane, p),
        Err(Error::BadParticle { particle: 0, .. })
    ));
    assert_eq!(
        dem.insert(&plane, ball(50.0, 0.0, 1.0, [0.0; 3])),
        Err(Error::BadParticle {
            what: "position outside the mesh",
            particle: 0
        })
    );
    assert!(dem.is_empty());
}

/// A particle with more simultaneous contacts than its list holds (capacity 2, three
/// overlapping neighbours of higher index) stops the step with `TooManyContacts` naming
/// it.
#[test]
fn contact_list_overflow_is_an_error() {
    let mut buf = DemBuffers::<f64, 2>::new(DemLayout::new(4, 16));
    let mut dem: Dem<'_, f64, 2> = buf.dem(params()).unwrap();
    let plane = FlatPlane::new(-10.0, 10.0);
    let dry = UniformFlow::dry();
    dem.insert(&plane, ball(0.0, 0.0, 1.0, [0.0; 3])).unwrap();
    dem.insert(&plane, ball(0.019, 0.0, 1.0, [0.0; 3])).unwrap();
    dem.insert(&plane, ball(-0.019, 0.0, 1.0, [0.0; 3]))
        .unwrap();
    dem.insert(&plane, ball(0.0, 0.019, 1.0, [0.0; 3])).unwrap();
    assert_eq!(
        dem.advance(&plane, &dry, 0.0, 1e-3),
        Err(Error::TooManyContacts {
            particle: 0,
            capacity: 2
        })
    );
}

/// Bad parameters and short buffers are refused at construction.
#[test]
fn bad_parameters_and_short_buffers() {
    let layout = DemLayout::new(4, 16);
    let mut reals = vec![0.0f64; layout.reals()];
    let mut words = vec![0u32; layout.words()];
    let mut lists = vec![ContactList::<f64, DEFAULT_CONTACTS>::new(); layout.contact_lists()];
    let mut p = params();
    p.restitution = 0.0;
    assert!(matches!(
        Dem::<f64, DEFAULT_CONTACTS>::new(p, layout, &mut reals, &mut words, &mut lists),
        Err(Error::BadParameter {
            what: "restitution",
            ..
        })
    ));
    let mut p = params();
    p.steps_per_contact = 1.5;
    assert!(matches!(
        Dem::<f64, DEFAULT_CONTACTS>::new(p, layout, &mut reals, &mut words, &mut lists),
        Err(Error::BadParameter {
            what: "steps_per_contact",
            ..
        })
    ));
    let n = reals.len() - 1;
    assert!(matches!(
        Dem::<f64, DEFAULT_CONTACTS>::new(
            params(),
            layout,
            &mut reals[..n],
            &mut words,
            &mut lists
        ),
        Err(Error::StorageTooSmall { .. })
    ));
    assert!(Dem::<f64, DEFAULT_CONTACTS>::new(
        params(),
        layout,
        &mut reals,
        &mut words,
        &mut lists
    )
    .is_ok());
    assert!(matches!(
        Dem::<f64, DEFAULT_CONTACTS>::new(params(), layout, &mut reals, &mut words, &mut lists)
            .unwrap()
            .advance(&FlatPlane::new(0.0, 1.0), &UniformFlow::dry(), 0.0, -1.0),
        Err(Error::BadParameter {
            what: "dt_fluid",
            ..
        })
    ));
}

/// A particle that leaves the mesh is reported as exited with the time and place, is no
/// longer moved, and the others carry on. Norm: the exit time is within one sub-step after
/// the analytic crossing time `(half − x₀)/v`.
#[test]
fn exit_is_reported_with_time_and_place() {
    let mut p = params();
    p.gravity = 0.0;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 16));
    let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
    let plane = FlatPlane::new(0.0, 1.0);
    let dry = UniformFlow::dry();
    dem.insert(&plane, ball(0.5, 0.0, 1.0, [2.0, 0.0, 0.0]))
        .unwrap();
    dem.insert(&plane, ball(0.0, 0.0, 1.0, [0.0, 0.1, 0.0]))
        .unwrap();
    let mut t = 0.0;
    let mut exited = 0;
    let mut dt_sub = 0.0f64;
    for _ in 0..50 {
        let rep = dem.advance(&plane, &dry, t, 0.01).unwrap();
        exited += rep.exited;
        dt_sub = dt_sub.max(rep.dt_max);
        t += 0.01;
    }
    assert_eq!(exited, 1);
    match dem.state(0).unwrap() {
        ParticleState::Exited {
            t: te,
            position,
            last_element,
        } => {
            assert!(
                te >= 0.25 && te <= 0.25 + dt_sub * 1.000001,
                "exit time {te}"
            );
            assert!(position[0] > 1.0 && position[0] <= 1.0 + 2.0 * dt_sub * 1.000001);
            assert_eq!(last_element, 0);
            assert_eq!(dem.position(0).unwrap(), position);
        }
        s => panic!("particle 0 should have exited, is {s:?}"),
    }
    assert_eq!(dem.state(1).unwrap(), ParticleState::Moving);
    assert!((dem.position(1).unwrap()[1] - 0.05).abs() < 1e-12);
}

/// A particle that comes to rest on the bed is labelled deposited and is still simulated:
/// launched again, it is moving. Exact outcomes.
#[test]
fn deposited_and_remobilised() {
    let mut p = params();
    p.ct_ratio = 1.0;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
    let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
    let plane = FlatPlane::new(0.0, 10.0);
    let dry = UniformFlow::dry();
    dem.insert(&plane, ball(0.0, 0.0, 0.0101, [0.0; 3]))
        .unwrap();
    let mut t = 0.0;
    for _ in 0..50 {
        dem.advance(&plane, &dry, t, 0.01).unwrap();
        t += 0.01;
    }
    assert_eq!(dem.state(0).unwrap(), ParticleState::Deposited);
    dem.set_velocity(0, [1.0, 0.0, 0.0]).unwrap();
    dem.advance(&plane, &dry, t, 0.01).unwrap();
    assert_eq!(dem.state(0).unwrap(), ParticleState::Moving);
}
