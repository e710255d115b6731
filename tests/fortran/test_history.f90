!> The history sub-models of docs/model.md, section 2, against values computed by hand:
!> the Mindlin spring (stick, the turn of its history into the tangent plane, the
!> Coulomb cap and the history it leaves), the sds rolling resistance (its spring, cap and
!> moment), and the composed law with k_t = 8 G* a, a = sqrt(delta r*), for E = 1e8 Pa,
!> nu = 0.25, r_i = r_j = 0.01 m.
program test_history
  use pypack_kinds, only: dp
  use pypack_contact, only: contact_model, mindlin_friction, sds_rolling, &
                            effective_modulus, effective_shear_modulus, hertz_stiffness, &
                            tangential_mindlin, rolling_sds
  use pypack_integrate_3d, only: contact_law
  use forces_helper, only: expect, failures
  implicit none (type, external)
  real(dp), parameter :: dt = 1.0e-6_dp, kt = 5.0e4_dp, eta = 2.0_dp
  real(dp) :: slip(3), ft(3), u(3), nz(3), roll(3), fr(3), fvec(3), mvec(3), mroll(3)
  real(dp) :: estar, gstar, rstar, delta, k, a
  type(contact_model) :: law

  nz = [0.0_dp, 0.0_dp, 1.0_dp]

  ! Stick: no history yet, j's contact point moves at u = -0.01 x relative to i's; one
  ! step leaves slip = 1e-8 x and F_t = -k_t slip + eta u.
  slip = 0.0_dp
  u = [-0.01_dp, 0.0_dp, 0.0_dp]
  call mindlin_friction(3, nz, kt, eta, 10.0_dp, u, dt, slip, ft)
  call expect('stick: slip += -u dt', slip(1), 1.0e-8_dp, 1.0e-14_dp)
  call expect('stick: F_t = -k_t slip + eta u', ft(1), -kt * 1.0e-8_dp - eta * 0.01_dp, 1.0e-14_dp)
  call expect('stick: no other component', maxval(abs(ft(2:3))), 0.0_dp, 0.0_dp)

  ! The frame turns: slip (3, 0, 4) um against the normal z is laid into the plane with
  ! its length, 5 um along x; at rest F_t = -k_t 5 um.
  slip = [3.0e-6_dp, 0.0_dp, 4.0e-6_dp]
  u = 0.0_dp
  call mindlin_friction(3, nz, kt, eta, 10.0_dp, u, dt, slip, ft)
  call expect('turn: length kept in the plane', slip(1), 5.0e-6_dp, 1.0e-14_dp)
  call expect('turn: no normal part left', abs(slip(3)), 0.0_dp, 0.0_dp)
  call expect('turn: force of the turned spring', ft(1), -kt * 5.0e-6_dp, 1.0e-14_dp)

  ! Coulomb: slip 1e-4 x would give 5 N against fcrit = 1 N; the force is cut to 1 N along
  ! its direction, and slip becomes (eta u - F_t) / k_t (here u = 0.001 y).
  slip = [1.0e-4_dp, 0.0_dp, 0.0_dp]
  u = [0.0_dp, 1.0e-3_dp, 0.0_dp]
  call mindlin_friction(3, nz, kt, eta, 1.0_dp, u, dt, slip, ft)
  call expect('slip: |F_t| = mu F_n', sqrt(sum(ft**2)), 1.0_dp, 1.0e-14_dp)
  ! trial force -k_t (1e-4 x - u dt) + eta u, cut to length 1
  ft = ft - [-kt * 1.0e-4_dp, kt * 1.0e-3_dp * dt + eta * 1.0e-3_dp, 0.0_dp] &
            / sqrt((kt * 1.0e-4_dp)**2 + (kt * 1.0e-3_dp * dt + eta * 1.0e-3_dp)**2)
  call expect('slip: along the trial force', maxval(abs(ft)), 0.0_dp, 0.0_dp)
  ft = [-kt * 1.0e-4_dp, kt * 1.0e-3_dp * dt + eta * 1.0e-3_dp, 0.0_dp] &
       / sqrt((kt * 1.0e-4_dp)**2 + (kt * 1.0e-3_dp * dt + eta * 1.0e-3_dp)**2)
  call expect('slip: history gives the capped force', -kt * slip(1) + eta * u(1), ft(1), 1.0e-12_dp)
  call expect('slip: history gives the capped force, y', -kt * slip(2) + eta * u(2), ft(2), 1.0e-12_dp)

  ! sds rolling: vroll = 0.02 x for one step from rest: roll = 2e-8 x,
  ! F_r = -k_roll roll - gamma vroll; capped at 0.001 N beyond.
  roll = 0.0_dp
  call sds_rolling(3, nz, 1.0e3_dp, 0.01_dp, 1.0_dp, [0.02_dp, 0.0_dp, 0.0_dp], dt, roll, fr)
  call expect('rolling spring: roll += vroll dt', roll(1), 2.0e-8_dp, 1.0e-14_dp)
  call expect('rolling spring: F_r', fr(1), -1.0e3_dp * 2.0e-8_dp - 0.01_dp * 0.02_dp, 1.0e-14_dp)
  roll = [1.0e-3_dp, 0.0_dp, 0.0_dp]
  call sds_rolling(3, nz, 1.0e3_dp, 0.01_dp, 1.0e-3_dp, [0.0_dp, 0.0_dp, 0.0_dp], dt, roll, fr)
  call expect('rolling cap: |F_r| = mu_r F_n', fr(1), -1.0e-3_dp, 1.0e-14_dp)
  call expect('rolling cap: roll = -F_r / k_roll at rest', roll(1), 1.0e-6_dp, 1.0e-12_dp)

  ! Composed: Hertz pair with delta = 1e-4 m, at rest apart from u = -0.01 x; the Mindlin
  ! stiffness is 8 G* sqrt(delta r*) with G* from E and nu (hand values).
  estar = effective_modulus(1.0e8_dp, 0.25_dp, 1.0e8_dp, 0.25_dp)
  gstar = effective_shear_modulus(1.0e8_dp, 0.25_dp, 1.0e8_dp, 0.25_dp)
  call expect('G* = 1 / (2 (2 - nu)(1 + nu) / E x 2)', gstar, 1.0e8_dp / 2.5_dp / 3.5_dp, 1.0e-14_dp)
  rstar = 0.005_dp
  delta = 1.0e-4_dp
  k = hertz_stiffness(estar, rstar)
  a = sqrt(delta * rstar)
  law%tangential = tangential_mindlin
  law%mu = 0.5_dp
  law%kt_ratio = 6.0_dp * gstar / estar
  law%damping_t = 0.0_dp
  law%dt = dt
  law%rolling = rolling_sds
  law%k_roll = 1.0e3_dp
  law%mu_roll = 0.1_dp
  slip = 0.0_dp
  roll = 0.0_dp
  call contact_law(law, nz, delta, 0.0_dp, k, 0.0_dp, [-0.01_dp, 0.0_dp, 0.0_dp], &
                   [0.0_dp, 0.02_dp, 0.0_dp], rstar, .true., slip, roll, fvec, mvec, mroll)
  call expect('law: normal Hertz force on i', fvec(3), -k * delta**1.5_dp, 1.0e-14_dp)
  call expect('law: tangential 8 G* a (-u dt)', fvec(1), -8.0_dp * gstar * a * 1.0e-8_dp, 1.0e-12_dp)
  call expect('law: n x F_t', mvec(2), fvec(1), 1.0e-14_dp)
  call expect('law: rolling moment -r* n x F_r', mroll(1), &
              -rstar * (-(-1.0e3_dp * 2.0e-8_dp)), 1.0e-12_dp)

  if (failures > 0) then
    print '(a, i0, a)', 'test_history: ', failures, ' failures'
    error stop 1
  end if
  print '(a)', 'test_history: Mindlin and sds sub-models equal the hand-computed values'
end program test_history
