!> RSA of one layer: no overlap (brute force over all pairs, old particles included),
!> every particle inside the slab and the walls, the target volume reached, the same
!> layer from the same state, and the saturation status past RSA's reach.
program test_rsa
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_kinds, only: dp, pi, status_ok, status_rsa_saturated
  use pypack_rsa, only: rsa_layer, law_congruent, law_gaussian
  implicit none (type, external)
  integer, parameter :: capacity = 4000
  real(dp) :: x_old(3, 2), r_old(2), x(3, capacity), r(capacity), x2(3, capacity), r2(capacity)
  real(dp) :: box(2), volume
  integer(int64) :: state(6), start(6), tries
  integer :: n, n2, status, i, j, failures

  failures = 0
  box = [0.5_dp, 0.4_dp]
  ! Two old spheres poking into the slab [0.1, 0.25] from below.
  x_old(:, 1) = [0.2_dp, 0.2_dp, 0.09_dp]
  x_old(:, 2) = [0.3_dp, 0.1_dp, 0.10_dp]
  r_old = 0.03_dp
  start = [12345_int64, 67890_int64, 13579_int64, 24680_int64, 11111_int64, 22222_int64]
  state = start
  call rsa_layer(x_old, r_old, box, [0.0_dp, 0.0_dp], 0.0_dp, 0.1_dp, 0.25_dp, 0.25_dp * 0.5_dp * 0.4_dp * 0.15_dp, &
                 law_gaussian, 0.0_dp, 0.012_dp, 0.003_dp, 0.006_dp, 0.02_dp, .false., state, &
                 100000, x, r, n, tries, status)
  if (status /= status_ok .or. n < 10) call fail('layer not placed')
  volume = sum(4.0_dp / 3.0_dp * pi * r(1:n)**3)
  if (volume < 0.25_dp * 0.5_dp * 0.4_dp * 0.15_dp) call fail('target volume not reached')
  do i = 1, n
    if (r(i) < 0.006_dp .or. r(i) > 0.02_dp) call fail('radius outside [min, max]')
    if (any(x(1:2, i) - r(i) < 0.0_dp) .or. any(x(1:2, i) + r(i) > box)) call fail('outside a wall')
    if (x(3, i) - r(i) < 0.1_dp .or. x(3, i) + r(i) > 0.25_dp) call fail('outside the slab')
    do j = 1, 2
      if (sum((x(:, i) - x_old(:, j))**2) < (r(i) + r_old(j))**2) call fail('overlaps an old one')
    end do
    do j = i + 1, n
      if (sum((x(:, i) - x(:, j))**2) < (r(i) + r(j))**2) call fail('overlap in the layer')
    end do
  end do
  state = start
  call rsa_layer(x_old, r_old, box, [0.0_dp, 0.0_dp], 0.0_dp, 0.1_dp, 0.25_dp, 0.25_dp * 0.5_dp * 0.4_dp * 0.15_dp, &
                 law_gaussian, 0.0_dp, 0.012_dp, 0.003_dp, 0.006_dp, 0.02_dp, .false., state, &
                 100000, x2, r2, n2, tries, status)
  if (n2 /= n .or. any(x2(:, 1:n) /= x(:, 1:n)) .or. any(r2(1:n) /= r(1:n))) &
    call fail('same state, different layer')
  ! Congruent spheres at phi0 = 0.5, beyond RSA's 0.38 in 3D: saturation, not a hang.
  state = start
  call rsa_layer(x_old(:, 1:0), r_old(1:0), box, [0.0_dp, 0.0_dp], 0.0_dp, 0.0_dp, 0.1_dp, 0.5_dp * 0.5_dp * 0.4_dp * 0.1_dp, &
                 law_congruent, 0.01_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, .false., state, 2000, &
                 x, r, n, tries, status)
  if (status /= status_rsa_saturated) call fail('no saturation status at phi0 = 0.5')

  if (failures > 0) then
    print '(a, i0, a)', 'test_rsa: ', failures, ' failures'
    error stop 1
  end if
  print '(a, i0, a)', 'test_rsa: a layer of ', n2, ' spheres without overlap, inside slab and walls'

contains

  subroutine fail(what)
    character(*), intent(in) :: what
    failures = failures + 1
    print '(a)', 'test_rsa: ' // what
  end subroutine fail
end program test_rsa
