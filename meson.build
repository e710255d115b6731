project('pypack', 'c', 'fortran',
  version: '0.1.0',
  license: 'MIT',
  meson_version: '>= 1.1.0',
  default_options: ['buildtype=release', 'b_ndebug=if-release', 'warning_level=2',
                   'fortran_std=f2018',
                   'b_lto=true'],
)

py = import('python').find_installation(pure: false)
py_dep = py.dependency()
fc = meson.get_compiler('fortran')

# Safe for any x86-64 / aarch64 machine: -O3 from buildtype=release, no -ffast-math
# (the core relies on NaN checks). -Dnative=true adds -march=native. No source needs
# -fno-range-check (every constant fits its kind), so it is not used.
# The contact law (fortran/pypack_contact.f90) must be inlined into the pair loop, across
# modules, by LTO: -fno-semantic-interposition lets GCC inline the extension's exported
# module procedures (it would otherwise call each through the PLT, as if another library
# could replace it), and the composed law is above GCC's -O3 budget for inlining a
# procedure not declared inline (max-inline-insns-auto = 30; the paper's law, paper_law,
# and the walls' code around it need up to 200). Called, not inlined, it costs the pair
# loop 15-30 %. Neither changes any arithmetic.
fortran_args = fc.get_supported_arguments(['-fno-semantic-interposition',
                                           '--param=max-inline-insns-auto=200'])
if get_option('native')
  fortran_args += ['-march=native']
endif
omp_dep = dependency('openmp', language: 'fortran', required: get_option('openmp'))
add_project_arguments(fortran_args, language: 'fortran')

# meson refuses absolute include paths into the source tree (a .venv inside the
# checkout), so the numpy and f2py include directories are made relative.
incdir_numpy = run_command(py,
  ['-c', 'import os, numpy; print(os.path.relpath(numpy.get_include()))'],
  check: true).stdout().strip()
incdir_f2py = run_command(py,
  ['-c', 'import os, numpy.f2py; print(os.path.relpath(numpy.f2py.get_include()))'],
  check: true).stdout().strip()
inc_np = include_directories(incdir_numpy, incdir_f2py)

# The settling loop is one body (fortran/pypack_integrate.inc) compiled once per
# dimension. meson (checked with 1.12) passes no -MD to gfortran, so a Fortran `include`
# is not tracked, whatever the included file's suffix (a touched pypack_integrate_body.f90
# left ninja with "no work to do"); each module is therefore expanded from its wrapper at
# build time, with both files as tracked inputs.
integrate_sources = []
foreach d : ['2d', '3d']
  integrate_sources += custom_target('pypack_integrate_' + d,
    input: ['fortran/pypack_integrate_' + d + '.f90.in', 'fortran/pypack_integrate.inc',
            'fortran/pypack_pair_row.inc'],
    output: 'pypack_integrate_' + d + '.f90',
    command: [py, files('fortran/expand_include.py'), '@INPUT0@', '@OUTPUT@'],
  )
endforeach

# The Fortran core; one static library serves the extension and the Fortran unit tests.
core_sources = files(
  'fortran/pypack_kinds.f90',
  'fortran/pypack_params.f90',
  'fortran/pypack_contact.f90',
  'fortran/pypack_cells.f90',
  'fortran/pypack_random.f90',
  'fortran/pypack_rsa.f90',
) + integrate_sources
core_lib = static_library('pypack_core', core_sources,
  dependencies: omp_dep,
  pic: true,
)

api_source = files('fortran/pypack_core_api.f90')
core_wrapper = custom_target('_coremodule',
  input: api_source,
  output: ['_coremodule.c', '_core-f2pywrappers.f'],
  command: [py, '-m', 'numpy.f2py', '@INPUT@', '-m', '_core', '--lower',
            '--build-dir', '@OUTDIR@'],
)

# f2py's generated C trips warning_level=2 in ways that are f2py's own; only those
# three warnings are silenced, and only for this target.
py.extension_module('_core',
  [api_source, core_wrapper, incdir_f2py / 'fortranobject.c'],
  c_args: ['-Wno-unused-parameter', '-Wno-cast-function-type',
           '-Wno-missing-field-initializers'],
  include_directories: inc_np,
  link_with: core_lib,
  dependencies: [py_dep, omp_dep],
  install: true,
  subdir: 'pypack',
)

# The Python layer, whole: every module, subpackage and data file under pypack/.
install_subdir('pypack', install_dir: py.get_install_dir(),
  exclude_directories: ['__pycache__'])

subdir('tests/fortran')
