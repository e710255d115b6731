!> Linked-cell grid (counting sort into CSR) and a half Verlet neighbour list.
!> Along an open axis the grid spans the particles' bounding box; along a periodic axis
!> (period > 0) it tiles [0, period) and wraps, and distances take the minimum image.
!> The list holds each pair once (j > i) whose centre distance is below
!> max(r_i + r_j, cutoff) + skin; the caller rebuilds it when some particle has moved
!> more than skin / 2 since the last build, which keeps every contact in the list.
module pypack_cells
  use pypack_kinds, only: dp, status_ok, status_invalid_input
  implicit none (type, external)
  private
  public :: cell_grid, neighbour_list, grid_build, neighbour_list_build, neighbour_rows, &
            min_image

  type :: cell_grid
    integer :: ncell(3) = 1               !< cells per axis (1 along unused axes)
    real(dp) :: origin(3) = 0.0_dp        !< lower corner, m
    real(dp) :: cell_size = 0.0_dp        !< edge length along open axes, m
    real(dp) :: width(3) = 0.0_dp         !< cell width per axis (>= cell_size), m
    real(dp) :: period(3) = 0.0_dp        !< period per axis, m (0: open)
    integer, allocatable :: start(:)      !< (ncells+1) CSR offsets into items
    integer, allocatable :: items(:)      !< (n) particle indices sorted by cell
    integer, allocatable :: cell_of(:)    !< (n) linear cell index of each particle, 0-based
  end type cell_grid

  type :: neighbour_list
    integer :: npairs = 0
    integer, allocatable :: start(:)      !< (n+1) CSR offsets into items
    integer, allocatable :: items(:)      !< partners j > i of particle i
  end type neighbour_list

contains

  !> Sort particles into cells of edge >= min_size by counting sort.
  !> Cells are enlarged when the bounding box would need more than about 4 n cells,
  !> so that a stray particle cannot make the grid huge (larger cells stay correct).
  !> period(k) > 0 makes axis k periodic on [0, period(k)): it needs period(k) >=
  !> 2 min_size, so that the minimum image is the only image within reach.
  subroutine grid_build(grid, x, min_size, status, period)
    type(cell_grid), intent(inout) :: grid
    real(dp), intent(in) :: x(:, :)
    real(dp), intent(in) :: min_size
    integer, intent(out) :: status
    real(dp), intent(in), optional :: period(3)
    integer :: nd, n, i, k, c, ntotal
    real(dp) :: lo(3), hi(3), cs, cells(3)
    integer, allocatable :: fill(:)

    nd = size(x, 1)
    n = size(x, 2)
    status = status_ok
    grid%period = 0.0_dp
    if (present(period)) grid%period(1:nd) = max(0.0_dp, period(1:nd))
    if (min_size <= 0.0_dp .or. nd < 2 .or. nd > 3) then
      status = status_invalid_input
      return
    end if
    if (any(grid%period(1:nd) > 0.0_dp .and. grid%period(1:nd) < 2.0_dp * min_size)) then
      status = status_invalid_input
      return
    end if
    lo = 0.0_dp
    hi = 0.0_dp
    if (n > 0) then
      lo(1:nd) = minval(x, dim=2)
      hi(1:nd) = maxval(x, dim=2)
    end if
    where (grid%period > 0.0_dp)
      lo = 0.0_dp
      hi = grid%period
    end where
    cs = min_size
    ! Count cells in real arithmetic first: a stray particle far away must enlarge the
    ! cells, not overflow the integer cell counts.
    do
      cells = 1.0_dp
      where (grid%period(1:nd) > 0.0_dp)
        cells(1:nd) = max(1.0_dp, aint(grid%period(1:nd) / cs))
      elsewhere
        cells(1:nd) = aint((hi(1:nd) - lo(1:nd)) / cs) + 1.0_dp
      end where
      if (product(cells(1:nd)) <= 4.0_dp * n + 64.0_dp) exit
      cs = cs * 1.25_dp
    end do
    grid%ncell = 1
    grid%ncell(1:nd) = int(cells(1:nd))
    grid%cell_size = cs
    grid%width = cs
    where (grid%period > 0.0_dp) grid%width = grid%period / grid%ncell
    grid%origin = lo
    ntotal = product(grid%ncell)

    if (allocated(grid%start)) deallocate(grid%start)
    if (allocated(grid%items)) deallocate(grid%items)
    if (allocated(grid%cell_of)) deallocate(grid%cell_of)
    allocate(grid%start(ntotal + 1), grid%items(n), grid%cell_of(n), fill(ntotal))

    grid%start = 0
    do i = 1, n
      c = 0
      do k = nd, 1, -1
        c = c * grid%ncell(k) + cell_index(grid, k, x(k, i))
      end do
      grid%cell_of(i) = c
      grid%start(c + 2) = grid%start(c + 2) + 1
    end do
    grid%start(1) = 1
    do c = 2, ntotal + 1
      grid%start(c) = grid%start(c) + grid%start(c - 1)
    end do
    fill = grid%start(1:ntotal)
    do i = 1, n
      c = grid%cell_of(i) + 1
      grid%items(fill(c)) = i
      fill(c) = fill(c) + 1
    end do
  end subroutine grid_build

  !> Cell of coordinate xk along axis k (0-based), wrapped on a periodic axis.
  pure integer function cell_index(grid, k, xk)
    type(cell_grid), intent(in) :: grid
    integer, intent(in) :: k
    real(dp), intent(in) :: xk
    if (grid%period(k) > 0.0_dp) then
      cell_index = min(grid%ncell(k) - 1, int(modulo(xk, grid%period(k)) / grid%width(k)))
    else
      cell_index = min(grid%ncell(k) - 1, int((xk - grid%origin(k)) / grid%width(k)))
    end if
  end function cell_index

  !> dx reduced to its minimum image along the periodic axes (period > 0).
  pure subroutine min_image(dx, period)
    real(dp), intent(inout) :: dx(:)
    real(dp), intent(in) :: period(:)
    integer :: k
    do k = 1, size(dx)
      if (period(k) > 0.0_dp) dx(k) = dx(k) - period(k) * anint(dx(k) / period(k))
    end do
  end subroutine min_image

  !> Build the half neighbour list from the grid: pairs j > i with
  !> |x_j - x_i| < max(r_i + r_j, cutoff) + skin (minimum image on periodic axes). The
  !> grid's cells must be at least max(2 r_max, cutoff) + skin wide. With rows = m < n,
  !> only the rows i <= m are filled: particles m+1..n are held fixed by the caller and
  !> need no pairs among themselves (docs/model.md, section 3, active zone).
  subroutine neighbour_list_build(nl, grid, x, r, cutoff, skin, rows)
    type(neighbour_list), intent(inout) :: nl
    type(cell_grid), intent(in) :: grid
    real(dp), intent(in) :: x(:, :), r(:)
    real(dp), intent(in) :: cutoff, skin
    integer, intent(in), optional :: rows
    integer :: n, nrows, count

    n = size(x, 2)
    nrows = n
    if (present(rows)) nrows = min(n, max(0, rows))
    if (allocated(nl%start)) then
      if (size(nl%start) /= n + 1) deallocate(nl%start)
    end if
    if (.not. allocated(nl%start)) allocate(nl%start(n + 1))
    if (.not. allocated(nl%items)) allocate(nl%items(max(16, 8 * n)))
    count = 0
    call neighbour_rows(grid, x, r, cutoff, skin, 1, nrows, nl%start, nl%items, count)
    nl%start(nrows + 1:n + 1) = count + 1   ! held particles' rows are empty
    nl%npairs = count
  end subroutine neighbour_list_build

  !> The partners j > i of the rows i = first..last, appended to items(count+1:) (grown
  !> when full); start(i) is where row i begins in items. Rows in disjoint ranges can be
  !> built at once, each into its own items, and concatenated (the threads of settle).
  subroutine neighbour_rows(grid, x, r, cutoff, skin, first, last, start, items, count)
    type(cell_grid), intent(in) :: grid
    real(dp), intent(in) :: x(:, :), r(:)
    real(dp), intent(in) :: cutoff, skin
    integer, intent(in) :: first, last
    integer, intent(inout) :: start(:)
    integer, allocatable, intent(inout) :: items(:)
    integer, intent(inout) :: count
    integer :: nd, i, j, k, c, cx(3), o1, o2, o3, lo3(3), hi3(3), nb, cell, cc(3), ncell(3)
    real(dp) :: reach, d2, dx(size(x, 1)), inv_period(size(x, 1)), period(3)
    logical :: periodic
    integer, allocatable :: grown(:)

    nd = size(x, 1)
    if (.not. allocated(items)) allocate(items(max(16, 8 * max(0, last - first + 1))))
    lo3 = 0
    hi3 = 0
    lo3(1:nd) = -1
    hi3(1:nd) = 1
    ncell = grid%ncell
    period = grid%period
    ! A periodic axis of one or two cells: each distinct neighbour cell once.
    where (period(1:nd) > 0.0_dp .and. ncell(1:nd) == 2) lo3(1:nd) = 0
    where (period(1:nd) > 0.0_dp .and. ncell(1:nd) == 1)
      lo3(1:nd) = 0
      hi3(1:nd) = 0
    end where
    periodic = any(period(1:nd) > 0.0_dp)
    inv_period = 0.0_dp
    where (period(1:nd) > 0.0_dp) inv_period = 1.0_dp / period(1:nd)
    cx = 0
    do i = first, last
      start(i) = count + 1
      c = grid%cell_of(i)
      do k = 1, nd
        cx(k) = mod(c, ncell(k))
        c = c / ncell(k)
      end do
      do o3 = lo3(3), hi3(3)
        do o2 = lo3(2), hi3(2)
          do o1 = lo3(1), hi3(1)
            cc = cx + [o1, o2, o3]
            where (period > 0.0_dp) cc = modulo(cc, ncell)
            if (any(cc(1:nd) < 0 .or. cc(1:nd) >= ncell(1:nd))) cycle
            cell = 0
            do k = nd, 1, -1
              cell = cell * ncell(k) + cc(k)
            end do
            do nb = grid%start(cell + 1), grid%start(cell + 2) - 1
              j = grid%items(nb)
              if (j <= i) cycle
              reach = max(r(i) + r(j), cutoff) + skin
              dx = x(:, j) - x(:, i)
              if (periodic) dx = dx - period(1:nd) * anint(dx * inv_period)
              d2 = sum(dx**2)
              if (d2 >= reach * reach) cycle
              if (count == size(items)) then
                allocate(grown(2 * size(items)))
                grown(1:count) = items(1:count)
                call move_alloc(grown, items)
              end if
              count = count + 1
              items(count) = j
            end do
          end do
        end do
      end do
    end do
  end subroutine neighbour_rows
end module pypack_cells
