!> Random sequential addition of one layer (docs/model.md, section 1) on a linked-cell grid.
!> Each try draws a radius from the law, then a centre uniformly such that the particle
!> lies wholly inside the slab [z_lo, z_hi] and the lateral walls, and accepts it if it
!> overlaps no particle, old or new. Near saturation large radii fail more often
!> than small ones, so the placed sizes lean toward small radii. With keep_radius, a
!> drawn radius is instead retried until it is placed: the placed sizes follow the law
!> exactly, but a slab only a few large diameters thick can then saturate. Each try
!> costs O(1), so a layer costs O(N).
module pypack_rsa
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_kinds, only: dp, pi, status_ok, status_rsa_saturated, status_invalid_input, &
                          status_capacity
  use pypack_random, only: rng_uniform, rng_truncated_normal, rng_valid_state
  implicit none (type, external)
  private
  public :: rsa_layer, law_congruent, law_gaussian

  integer, parameter :: law_congruent = 0
  integer, parameter :: law_gaussian = 1

contains

  !> Fill the slab until the particle volume (disc areas in 2D) reaches target.
  !> x_old, r_old: particles already in the domain (only those reaching into the slab
  !> matter). box(1:nd-1): lateral extents. New particles go to x_new(:, 1:n_new).
  !> status: ok; rsa_saturated after max_tries consecutive failed tries;
  !> capacity when x_new/r_new are full (the caller grows them and calls again with the
  !> state it passed in); invalid_input when the law, the sizes or the state are invalid.
  subroutine rsa_layer(x_old, r_old, box, z_lo, z_hi, target, law, radius, mean, std, &
                       r_lo, r_hi, keep_radius, state, max_tries, x_new, r_new, n_new, tries, &
                       status)
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), z_lo, z_hi, target
    integer, intent(in) :: law, max_tries
    logical, intent(in) :: keep_radius
    real(dp), intent(in) :: radius, mean, std, r_lo, r_hi
    integer(int64), intent(inout) :: state(6)
    real(dp), intent(out) :: x_new(:, :), r_new(:)
    integer, intent(out) :: n_new, status
    integer(int64), intent(out) :: tries

    integer :: nd, capacity, n_old, ntot, ncell(3), ncells, i, fails, c
    real(dp) :: rmax, cs, lo(3), volume, r, xc(3), u
    integer, allocatable :: head(:), next(:)
    real(dp), allocatable :: xs(:, :), rs(:)

    nd = size(x_old, 1)
    capacity = size(r_new)
    n_old = size(r_old)
    n_new = 0
    tries = 0
    x_new = 0.0_dp
    r_new = 0.0_dp
    status = status_invalid_input
    if (.not. rng_valid_state(state) .or. (law /= law_congruent .and. law /= law_gaussian)) return
    rmax = merge(radius, r_hi, law == law_congruent)
    if (rmax <= 0.0_dp .or. z_hi - z_lo < 2.0_dp * rmax .or. any(box(1:nd - 1) < 2.0_dp * rmax)) return
    status = status_ok

    ! Grid over the slab and one cell below it (old particles poking into the slab).
    cs = 2.0_dp * max(rmax, maxval(r_old, mask=x_old(nd, :) + r_old > z_lo - 2.0_dp * rmax, dim=1))
    if (n_old == 0) cs = 2.0_dp * rmax
    lo = 0.0_dp
    lo(nd) = z_lo - cs
    ncell = 1
    ncell(1:nd - 1) = max(1, int(box(1:nd - 1) / cs))
    ncell(nd) = max(1, int((z_hi - lo(nd)) / cs))
    ncells = product(ncell)
    allocate(head(ncells), next(n_old + capacity), xs(nd, n_old + capacity), rs(n_old + capacity))
    head = 0
    ntot = 0
    do i = 1, n_old
      if (x_old(nd, i) + r_old(i) <= z_lo) cycle
      call insert(x_old(:, i), r_old(i))
    end do

    volume = 0.0_dp
    do while (volume < target)
      if (n_new == capacity) then
        status = status_capacity
        return
      end if
      fails = 0
      if (law == law_congruent) then
        r = radius
      else if (keep_radius) then
        call rng_truncated_normal(state, mean, std, r_lo, r_hi, r)
      end if
      do
        tries = tries + 1
        if (law == law_gaussian .and. .not. keep_radius) then
          call rng_truncated_normal(state, mean, std, r_lo, r_hi, r)
        end if
        do c = 1, nd - 1
          call rng_uniform(state, u)
          xc(c) = r + u * (box(c) - 2.0_dp * r)
        end do
        call rng_uniform(state, u)
        xc(nd) = z_lo + r + u * (z_hi - z_lo - 2.0_dp * r)
        if (.not. overlaps(xc(1:nd), r)) exit
        fails = fails + 1
        if (fails >= max_tries) then
          status = status_rsa_saturated
          return
        end if
      end do
      n_new = n_new + 1
      x_new(:, n_new) = xc(1:nd)
      r_new(n_new) = r
      call insert(xc(1:nd), r)
      if (nd == 2) then
        volume = volume + pi * r**2
      else
        volume = volume + (4.0_dp / 3.0_dp) * pi * r**3
      end if
    end do

  contains

    integer function cell_of(p)
      real(dp), intent(in) :: p(nd)
      integer :: k
      cell_of = 0
      do k = nd, 1, -1
        cell_of = cell_of * ncell(k) + min(ncell(k) - 1, max(0, int((p(k) - lo(k)) / cs)))
      end do
      cell_of = cell_of + 1
    end function cell_of

    subroutine insert(p, rp)
      real(dp), intent(in) :: p(nd), rp
      integer :: cell
      ntot = ntot + 1
      xs(:, ntot) = p
      rs(ntot) = rp
      cell = cell_of(p)
      next(ntot) = head(cell)
      head(cell) = ntot
    end subroutine insert

    !> Does a particle at p with radius rp overlap any stored one? Cells are >= 2 r_max
    !> wide, so the 3^nd block around p holds every candidate.
    logical function overlaps(p, rp)
      real(dp), intent(in) :: p(nd), rp
      integer :: k, o(3), cx(3), cell, j, o1, o2, o3
      overlaps = .false.
      cx = 0
      do k = 1, nd
        cx(k) = min(ncell(k) - 1, max(0, int((p(k) - lo(k)) / cs)))
      end do
      do o3 = merge(-1, 0, nd == 3), merge(1, 0, nd == 3)
        do o2 = -1, 1
          do o1 = -1, 1
            o = [o1, o2, o3]
            if (any(cx(1:nd) + o(1:nd) < 0 .or. cx(1:nd) + o(1:nd) >= ncell(1:nd))) cycle
            cell = 0
            do k = nd, 1, -1
              cell = cell * ncell(k) + cx(k) + o(k)
            end do
            j = head(cell + 1)
            do while (j > 0)
              if (sum((xs(:, j) - p)**2) < (rs(j) + rp)**2) then
                overlaps = .true.
                return
              end if
              j = next(j)
            end do
          end do
        end do
      end do
    end function overlaps
  end subroutine rsa_layer
end module pypack_rsa
