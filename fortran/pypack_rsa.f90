!> Random sequential addition of one layer (docs/model.md, section 1) on a linked-cell
!> grid. A try draws a centre uniformly such that the particle lies wholly inside the
!> slab [z_lo, z_hi] and the container (box walls, the curved wall of a cylinder, or
!> anywhere along a periodic axis), and accepts it if it overlaps no particle, old or
!> new (minimum image across periodic axes). Each try costs O(1), so a layer costs O(N).
!>
!> Two ways to choose the radii:
!> - rsa_layer draws them from a law while filling to a target volume. By default each
!>   try draws a new radius (the paper's reading): near saturation large radii fail more
!>   often, so the placed sizes lean small. With keep_radius a drawn radius is retried
!>   until it is placed.
!> - rsa_place places a given list of radii in the given order (the caller draws the
!>   layer's radii first and sorts them largest first); a radius that finds no place in
!>   max_tries tries is left out and reported, so the caller can carry it over, and so
!>   is every later radius at least as large, without tries (the list is sorted).
module pypack_rsa
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_kinds, only: dp, pi, status_ok, status_rsa_saturated, status_invalid_input, &
                          status_capacity
  use pypack_random, only: rng_uniform, rng_truncated_normal, rng_valid_state
  use pypack_cells, only: min_image
  implicit none (type, external)
  private
  public :: rsa_layer, rsa_place, law_congruent, law_gaussian

  integer, parameter :: law_congruent = 0
  integer, parameter :: law_gaussian = 1

  !> The container's lateral shape and the slab, with a linked-cell grid over them.
  type :: slab_grid
    integer :: nd = 3
    real(dp) :: box(2) = 0.0_dp          !< lateral extents (L, B), m
    real(dp) :: period(2) = 0.0_dp       !< lateral periods, m (0: wall)
    real(dp) :: radius = 0.0_dp          !< cylinder radius, m (0: box)
    real(dp) :: z_lo = 0.0_dp, z_hi = 0.0_dp
    integer :: ncell(3) = 1
    real(dp) :: lo(3) = 0.0_dp, width(3) = 0.0_dp
    integer :: ntot = 0
    integer, allocatable :: head(:), next(:)
    real(dp), allocatable :: xs(:, :), rs(:)
  end type slab_grid

contains

  !> Fill the slab until the particle volume (disc areas in 2D) reaches target.
  !> x_old, r_old: particles already in the domain (only those reaching into the slab
  !> matter). box(1:nd-1): lateral extents; period(1:nd-1) > 0 makes an axis periodic;
  !> cylinder_radius > 0 (3D) replaces the box by a cylinder through x = y = 0.
  !> New particles go to x_new(:, 1:n_new).
  !> status: ok; rsa_saturated after max_tries consecutive failed tries;
  !> capacity when x_new/r_new are full (the caller grows them and calls again with the
  !> state it passed in); invalid_input when the law, the sizes or the state are invalid.
  subroutine rsa_layer(x_old, r_old, box, period, cylinder_radius, z_lo, z_hi, target, law, &
                       radius, mean, std, r_lo, r_hi, keep_radius, state, max_tries, x_new, &
                       r_new, n_new, tries, status)
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), period(:), cylinder_radius
    real(dp), intent(in) :: z_lo, z_hi, target
    integer, intent(in) :: law, max_tries
    logical, intent(in) :: keep_radius
    real(dp), intent(in) :: radius, mean, std, r_lo, r_hi
    integer(int64), intent(inout) :: state(6)
    real(dp), intent(out) :: x_new(:, :), r_new(:)
    integer, intent(out) :: n_new, status
    integer(int64), intent(out) :: tries

    type(slab_grid) :: g
    integer :: nd, capacity, fails
    real(dp) :: rmax, volume, r, xc(3)

    nd = size(x_old, 1)
    capacity = size(r_new)
    n_new = 0
    tries = 0
    x_new = 0.0_dp
    r_new = 0.0_dp
    status = status_invalid_input
    if (.not. rng_valid_state(state) .or. (law /= law_congruent .and. law /= law_gaussian)) return
    rmax = merge(radius, r_hi, law == law_congruent)
    call grid_init(g, x_old, r_old, box, period, cylinder_radius, z_lo, z_hi, rmax, capacity, status)
    if (status /= status_ok) return

    volume = 0.0_dp
    r = radius
    do while (volume < target)
      if (n_new == capacity) then
        status = status_capacity
        return
      end if
      fails = 0
      if (law == law_gaussian .and. keep_radius) then
        call rng_truncated_normal(state, mean, std, r_lo, r_hi, r)
      end if
      do
        tries = tries + 1
        if (law == law_gaussian .and. .not. keep_radius) then
          call rng_truncated_normal(state, mean, std, r_lo, r_hi, r)
        end if
        call draw_centre(g, state, r, xc)
        if (.not. overlaps(g, xc(1:nd), r)) exit
        fails = fails + 1
        if (fails >= max_tries) then
          status = status_rsa_saturated
          return
        end if
      end do
      n_new = n_new + 1
      x_new(:, n_new) = xc(1:nd)
      r_new(n_new) = r
      call insert(g, xc(1:nd), r)
      volume = volume + particle_volume(nd, r)
    end do
  end subroutine rsa_layer

  !> Place radii(1), radii(2), ... in that order in the slab, each with at most max_tries
  !> tries; placed(k) tells whether radii(k) found a place, at x_new(:, k). The same
  !> container arguments as rsa_layer. status: ok (even if some radii were left out);
  !> invalid_input for invalid sizes or state.
  subroutine rsa_place(x_old, r_old, box, period, cylinder_radius, z_lo, z_hi, radii, state, &
                       max_tries, x_new, placed, n_new, tries, status)
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), period(:), cylinder_radius
    real(dp), intent(in) :: z_lo, z_hi, radii(:)
    integer(int64), intent(inout) :: state(6)
    integer, intent(in) :: max_tries
    real(dp), intent(out) :: x_new(:, :)
    logical, intent(out) :: placed(:)
    integer, intent(out) :: n_new, status
    integer(int64), intent(out) :: tries

    type(slab_grid) :: g
    integer :: nd, k, fails
    real(dp) :: xc(3), failed

    nd = size(x_old, 1)
    n_new = 0
    tries = 0
    x_new = 0.0_dp
    placed = .false.
    status = status_invalid_input
    if (.not. rng_valid_state(state) .or. size(radii) == 0) then
      if (size(radii) == 0 .and. rng_valid_state(state)) status = status_ok
      return
    end if
    if (minval(radii) <= 0.0_dp .or. size(placed) /= size(radii) .or. &
        size(x_new, 2) /= size(radii)) return
    call grid_init(g, x_old, r_old, box, period, cylinder_radius, z_lo, z_hi, maxval(radii), &
                   size(radii), status)
    if (status /= status_ok) return
    failed = huge(1.0_dp)
    do k = 1, size(radii)
      if (radii(k) >= failed) cycle        ! as large as one that found no place
      do fails = 1, max_tries
        tries = tries + 1
        call draw_centre(g, state, radii(k), xc)
        if (overlaps(g, xc(1:nd), radii(k))) cycle
        placed(k) = .true.
        n_new = n_new + 1
        x_new(:, k) = xc(1:nd)
        call insert(g, xc(1:nd), radii(k))
        exit
      end do
      if (.not. placed(k)) failed = radii(k)
    end do
  end subroutine rsa_place

  pure real(dp) function particle_volume(nd, r)
    integer, intent(in) :: nd
    real(dp), intent(in) :: r
    if (nd == 2) then
      particle_volume = pi * r**2
    else
      particle_volume = (4.0_dp / 3.0_dp) * pi * r**3
    end if
  end function particle_volume

  !> The grid over the slab and one cell below it (old particles poking into the slab),
  !> with room for n_new new particles; the old ones reaching into the slab inserted.
  subroutine grid_init(g, x_old, r_old, box, period, cylinder_radius, z_lo, z_hi, rmax, &
                       n_new, status)
    type(slab_grid), intent(out) :: g
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), period(:), cylinder_radius
    real(dp), intent(in) :: z_lo, z_hi, rmax
    integer, intent(in) :: n_new
    integer, intent(out) :: status
    integer :: nd, n_old, i, k
    real(dp) :: cs, extent

    status = status_invalid_input
    nd = size(x_old, 1)
    n_old = size(r_old)
    if (nd < 2 .or. nd > 3 .or. size(box) < nd - 1 .or. size(period) < nd - 1) return
    g%nd = nd
    g%box(1:nd - 1) = box(1:nd - 1)
    g%period(1:nd - 1) = max(0.0_dp, period(1:nd - 1))
    g%radius = cylinder_radius
    g%z_lo = z_lo
    g%z_hi = z_hi
    if (rmax <= 0.0_dp .or. z_hi - z_lo < 2.0_dp * rmax) return
    if (cylinder_radius > 0.0_dp) then
      if (nd /= 3 .or. any(g%period > 0.0_dp) .or. cylinder_radius < rmax) return
    else if (any(box(1:nd - 1) < 2.0_dp * rmax)) then
      return
    end if

    cs = 2.0_dp * rmax
    if (n_old > 0) cs = 2.0_dp * max(rmax, maxval(r_old, mask=x_old(nd, :) + r_old > &
                                                  z_lo - 2.0_dp * rmax, dim=1))
    g%width = cs
    do k = 1, nd - 1
      if (cylinder_radius > 0.0_dp) then
        g%lo(k) = -cylinder_radius
        extent = 2.0_dp * cylinder_radius
      else
        g%lo(k) = 0.0_dp
        extent = box(k)
      end if
      if (g%period(k) > 0.0_dp) then
        ! A periodic axis is tiled by its period; a cell narrower than 2 r_max would
        ! hide neighbours from the 3-cell search, so such a period is refused.
        if (g%period(k) < cs) return
        extent = g%period(k)
      end if
      g%ncell(k) = max(1, int(extent / cs))
      if (g%period(k) > 0.0_dp) g%width(k) = g%period(k) / g%ncell(k)
    end do
    g%lo(nd) = z_lo - cs
    g%ncell(nd) = max(1, int((z_hi - g%lo(nd)) / cs))
    allocate(g%head(product(g%ncell)), g%next(n_old + n_new), g%xs(nd, n_old + n_new), &
             g%rs(n_old + n_new))
    g%head = 0
    g%ntot = 0
    do i = 1, n_old
      if (x_old(nd, i) + r_old(i) <= z_lo) cycle
      call insert(g, x_old(:, i), r_old(i))
    end do
    status = status_ok
  end subroutine grid_init

  !> A centre for radius r, uniform over the places where the particle lies inside the
  !> slab and the container. The box draws one deviate per axis, lateral axes first.
  subroutine draw_centre(g, state, r, xc)
    type(slab_grid), intent(in) :: g
    integer(int64), intent(inout) :: state(6)
    real(dp), intent(in) :: r
    real(dp), intent(out) :: xc(3)
    integer :: c
    real(dp) :: u, reach
    xc = 0.0_dp
    if (g%radius > 0.0_dp) then
      reach = g%radius - r                ! centres within R - r of the axis, by rejection
      do
        call rng_uniform(state, u)
        xc(1) = (2.0_dp * u - 1.0_dp) * reach
        call rng_uniform(state, u)
        xc(2) = (2.0_dp * u - 1.0_dp) * reach
        if (xc(1)**2 + xc(2)**2 <= reach**2) exit
      end do
    else
      do c = 1, g%nd - 1
        call rng_uniform(state, u)
        if (g%period(c) > 0.0_dp) then
          xc(c) = u * g%period(c)
        else
          xc(c) = r + u * (g%box(c) - 2.0_dp * r)
        end if
      end do
    end if
    call rng_uniform(state, u)
    xc(g%nd) = g%z_lo + r + u * (g%z_hi - g%z_lo - 2.0_dp * r)
  end subroutine draw_centre

  !> Cell index of coordinate q along axis k, 0-based (wrapped on a periodic axis).
  pure integer function axis_cell(g, k, q)
    type(slab_grid), intent(in) :: g
    integer, intent(in) :: k
    real(dp), intent(in) :: q
    if (k < g%nd .and. g%period(min(k, 2)) > 0.0_dp) then
      axis_cell = min(g%ncell(k) - 1, int(modulo(q, g%period(k)) / g%width(k)))
    else
      axis_cell = min(g%ncell(k) - 1, max(0, int((q - g%lo(k)) / g%width(k))))
    end if
  end function axis_cell

  subroutine insert(g, p, rp)
    type(slab_grid), intent(inout) :: g
    real(dp), intent(in) :: p(:), rp
    integer :: cell, k
    g%ntot = g%ntot + 1
    g%xs(:, g%ntot) = p
    g%rs(g%ntot) = rp
    cell = 0
    do k = g%nd, 1, -1
      cell = cell * g%ncell(k) + axis_cell(g, k, p(k))
    end do
    g%next(g%ntot) = g%head(cell + 1)
    g%head(cell + 1) = g%ntot
  end subroutine insert

  !> Does a particle at p with radius rp overlap any stored one? Cells are >= 2 r_max
  !> wide, so the 3^nd block around p holds every candidate; along a periodic axis of one
  !> or two cells each distinct cell is visited once.
  logical function overlaps(g, p, rp)
    type(slab_grid), intent(in) :: g
    real(dp), intent(in) :: p(:), rp
    integer :: k, o(3), cx(3), cc(3), olo(3), ohi(3), cell, j, o1, o2, o3
    real(dp) :: dx(3)
    overlaps = .false.
    cx = 0
    olo = 0
    ohi = 0
    do k = 1, g%nd
      cx(k) = axis_cell(g, k, p(k))
      olo(k) = -1
      ohi(k) = 1
      if (k < g%nd) then
        if (g%period(k) > 0.0_dp .and. g%ncell(k) == 2) olo(k) = 0
        if (g%period(k) > 0.0_dp .and. g%ncell(k) == 1) ohi(k) = 0
        if (g%period(k) > 0.0_dp .and. g%ncell(k) == 1) olo(k) = 0
      end if
    end do
    do o3 = olo(3), ohi(3)
      do o2 = olo(2), ohi(2)
        do o1 = olo(1), ohi(1)
          o = [o1, o2, o3]
          cc = cx + o
          do k = 1, g%nd - 1
            if (g%period(k) > 0.0_dp) cc(k) = modulo(cc(k), g%ncell(k))
          end do
          if (any(cc(1:g%nd) < 0 .or. cc(1:g%nd) >= g%ncell(1:g%nd))) cycle
          cell = 0
          do k = g%nd, 1, -1
            cell = cell * g%ncell(k) + cc(k)
          end do
          j = g%head(cell + 1)
          do while (j > 0)
            dx(1:g%nd) = g%xs(:, j) - p
            call min_image(dx(1:g%nd - 1), g%period(1:g%nd - 1))
            if (sum(dx(1:g%nd)**2) < (g%rs(j) + rp)**2) then
              overlaps = .true.
              return
            end if
            j = g%next(j)
          end do
        end do
      end do
    end do
  end function overlaps
end module pypack_rsa
