import os
import shutil
import sys
import tempfile
from pathlib import Path

# the benchmark runner and its NumPy reference live in bench/, outside the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

# One persistent compilation cache for the whole run, shared by the xdist workers and the notebook kernels
# they start (they inherit the environment): each solver program is compiled once per run, not once per
# process. Set before JAX is imported, which reads these variables then. A fresh folder per run.
_OWN_CACHE = "JAX_COMPILATION_CACHE_DIR" not in os.environ
if _OWN_CACHE:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="brdffit-tests-jax-cache-")
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.2"

# brdffit's stored programs (brdffit._programs) off for the run, except where tests/test_programs.py turns them on:
# the other tests check the plain-jit path that a library user without a cache directory gets
os.environ.setdefault("BRDFFIT_PROGRAMS", "0")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_cpu_enable_async_dispatch", False)  # as the command line runs (brdffit._cli)


def pytest_unconfigure(config):
    if _OWN_CACHE and not hasattr(config, "workerinput"):  # the controller made it; workers inherited it
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)


# The longest tests (over ~40 s each on 2 cores: whole pipelines, real-file MCMC, multi-device batches) run in a
# second pass (`make test-heavy`, run by CI after `make test`), so that the everyday suite stays under ten minutes.
HEAVY = {
    *(f"test_realdata.py::test_the_default_reproduces_the_signal_as_an_unweighted_fit_does[{name}]" for name in (
        "alta_cea_retro_3M_yellow.dat", "cornell_garnet_red.astm", "cornell_krylon_blue.astm",
        "rgl_golden_paper_pgII.txt", "rgl_satin_rosaline_rgb.bsdf", "rgl_vch_golden_yellow_rgb.bsdf",
        "zemax_radiant_imaging_sphere.bsdf")),
    "test_noise_and_adequacy.py::test_the_default_reproduces_a_near_mirror_peak_as_an_unweighted_fit_does[3-in-plane-0.02-rgb-detector]",
    "test_noise_and_adequacy.py::test_the_default_reproduces_a_near_mirror_peak_as_an_unweighted_fit_does[6-hemisphere-0.03-None-detector]",
    "test_lsq.py::test_sharded_batch_on_two_cpu_devices",
    "test_lsq.py::test_fit_many_matches_single_fits_with_different_sizes",
    "test_compare.py::test_one_lobe_on_coat_and_base_data_asks_for_a_second_and_two_lobes_separate_them",
    "test_notebooks_and_demo.py::test_demo_writes_every_report",
    "test_notebooks_and_demo.py::test_notebook_executes_in_quick_mode[03_speed_vs_accuracy.ipynb]",
    "test_realdata.py::test_mcmc_posterior_under_misfit_is_as_wide_as_the_robust_interval",
    "test_realdata.py::test_the_two_halves_of_a_real_file_agree_within_the_stated_error_bars[rgl_golden_paper_pgII.txt]",
    "test_realdata.py::test_the_two_halves_of_a_real_file_agree_within_the_stated_error_bars[cornell_garnet_red.astm]",
    "test_realdata.py::test_select_and_compare_run_on_a_spectral_file",
    "test_realdata.py::test_default_fit_is_plausible_and_explains_the_signal[path0-red]",
    "test_uncertainty.py::test_jackknife_and_bootstrap_refit_the_clusters_as_one_batch",
    "test_uncertainty.py::test_robust_interval_covers_the_one_lobe_optimum_of_two_lobe_data",
    "test_mcmc.py::test_integrating_kd_ks_out_gives_the_posterior_of_sampling_them",
    "test_distributed.py::test_two_processes_fit_one_batch_and_agree_with_one_process",
    "test_stability.py::test_batch_fallback_matches_single_fits",
    "test_stability.py::test_the_float32_grid_ranks_the_starts_as_float64_at_any_sigma[1.0]",
    "test_programs.py::test_a_warm_process_fits_without_tracing_the_solver",
    "test_mcmc.py::test_ctrl_c_during_mcmc_exits_130_with_one_line_and_resume_finishes",
    "test_visual.py::test_one_lobe_on_coat_and_base_is_visibly_wrong_and_its_p95_checks_out_independently",
    "test_visual.py::test_a_spectral_file_is_judged_in_colour_and_an_uncalibrated_one_says_its_scale",
    "test_realdata.py::test_the_two_halves_of_a_real_file_agree_within_the_stated_error_bars[cornell_krylon_blue.astm]",
    "test_realdata.py::test_default_fit_is_plausible_and_explains_the_signal[path1-blue]",
    "test_stability.py::test_float32_says_when_it_is_not_enough",
    "test_stability.py::test_the_float32_grid_ranks_the_starts_as_float64_at_any_sigma[1e-25]",
    "test_stability.py::test_eight_decades_of_dynamic_range",
    "test_visual.py::test_select_visual_keeps_fresnel_for_glass_to_85_and_drops_it_for_a_metal_within_60",
    "test_search.py::test_thorough_reports_both_basins_of_aluminium_under_blinn",
    "test_notebooks_and_demo.py::test_notebook_executes_in_quick_mode[01_aluminium_and_mgo.ipynb]",
    "test_readers.py::test_zemax_fits_with_ggx_and_its_albedo_follows_the_tis",
    "test_explorer.py::test_a_comparison_explorer_toggles_every_candidate",
    # 20-40 s each: the everyday suite kept under ten minutes with a margin
    "test_batch.py::test_every_chunk_of_a_batch_has_one_width_whatever_the_count",
    "test_search.py::test_later_noise_passes_continue_from_the_previous_optimum",
    *(f"test_family.py::test_a_member_fitted_in_its_family_reaches_its_own_optimum_and_shares_one_program[{case}]"
      for case in ("None-members0", "log-members1")),
    "test_lsq.py::test_fixed_parameters_and_bounds",
    "test_explorer.py::test_a_posterior_fit_gives_the_curve_a_band_of_draws",
    # 20-45 s each on this machine's 2 cores: the everyday suite had grown to 12 min 17 s
    "test_batch.py::test_worker_threads_give_the_same_fits_as_one",
    "test_notebooks_and_demo.py::test_notebook_executes_in_quick_mode[02_phong_vs_torrance_sparrow.ipynb]",
    "test_realdata.py::test_every_residual_kind_converges_or_says_why[log]",
    "test_realdata.py::test_every_residual_kind_converges_or_says_why[e1]",
    "test_realdata.py::test_pgii_fit_peaks_at_the_mirror_direction",
    "test_readers.py::test_a_foreign_csv_loads_with_columns_and_a_signed_angle_means_the_other_side",
    "test_readers.py::test_the_retro_reflector_is_judged_inadequate_because_its_lobe_is_not_where_the_model_puts_it",
    "test_search.py::test_quick_reaches_the_grid_optimum_on_a_single_basin_problem",
    "test_compare.py::test_select_keeps_fresnel_for_mgo_at_70_degrees",
    "test_compare.py::test_select_drops_fresnel_for_aluminium",
    "test_lsq.py::test_cli_fit_json_and_exit_codes",
    "test_mitsuba.py::test_a_clear_coat_over_a_rough_base_is_separated_into_two_lobes",
    "test_noise_and_adequacy.py::test_a_two_lobe_material_fitted_with_one_lobe_is_not_described",
    "test_mcmc.py::test_the_channel_grid_gives_the_marginal_likelihood_of_segment_sums",
    "test_stability.py::test_the_float32_grid_ranks_the_starts_as_float64_at_any_sigma[1e+25]",
    "test_export_renderers.py::test_a_renderer_preset_recovers_its_parameters_from_the_specifications_brdf[gltf-truth0]",
    "test_export_renderers.py::test_a_renderer_preset_recovers_its_parameters_from_the_specifications_brdf[openpbr-truth1]",
    "test_export_renderers.py::test_principled_recovers_mitsubas_parameters_and_exports_back_to_it_exactly",
    *(f"test_export_renderers.py::test_real_files_state_a_deviation_for_every_target[{name}]" for name in (
        "alta_cea_retro_3M_yellow.dat", "cornell_garnet_red.astm", "cornell_krylon_blue.astm",
        "rgl_golden_paper_pgII.txt", "rgl_satin_rosaline_rgb.bsdf", "rgl_vch_golden_yellow_rgb.bsdf",
        "zemax_radiant_imaging_sphere.bsdf")),
    # 20-50 s each: the everyday suite had reached 11 min 6 s on a fresh clone
    "test_batch.py::test_a_batch_runs_on_one_thread_unless_asked",
    "test_channels_and_colour.py::test_per_channel_kd_with_a_shared_ks_is_solved_exactly",
    "test_lsq.py::test_torrance_sparrow_recovers_mgo_c2",
    "test_compare.py::test_blinn_phong_data_do_not_select_a_facet_model",
    "test_channels_and_colour.py::test_joint_fit_pools_the_roughness_information",
    # the visual objective, regions and Minnaert: 15-40 s each
    "test_realdata.py::test_fitting_garnet_for_what_shows_lowers_its_visible_misfit_as_an_independent_oracle_found",
    "test_visual_objective.py::test_the_visual_fit_shows_less_misfit_than_the_likelihood_fit_of_the_same_model",
    "test_visual_objective.py::test_the_visual_fit_of_the_right_model_recovers_it_within_its_sandwich_errors",
    # the visual objective's structured derivative against the plain one (two fits and jacfwd compiled, 22-27 s
    # each), and the rough coat's linearisation (one of three stays in the suite)
    "test_visual_objective.py::test_the_structured_derivative_is_the_chain_rule_of_the_residuals[rgb]",
    "test_visual_objective.py::test_the_structured_derivative_is_the_chain_rule_of_the_residuals[None]",
    "test_coated.py::test_the_integrals_linearise_to_their_forward_derivative[0.05-1.2]",
    "test_coated.py::test_the_integrals_linearise_to_their_forward_derivative[0.9-3.0]",
    "test_visual.py::test_a_misfit_confined_to_the_highlight_fails_there_and_the_right_model_passes",
    "test_diffuse_terms.py::test_a_limb_darkened_body_is_recovered_and_lambert_cannot_hide_it",
    "test_noise_and_adequacy.py::test_the_default_on_a_near_mirror_spectral_lacquer_explains_what_an_unweighted_fit_"
    "does_and_twice_the_same",
    # EON and Burley: recovery, fit_many + compare + MCMC, select's ladder (30-120 s each)
    "test_eon.py::test_a_rough_diffuse_body_is_recovered_and_lambert_cannot_hide_it[eon+trowbridge-reitz+v-groove+fresnel-truth0]",
    "test_eon.py::test_a_rough_diffuse_body_is_recovered_and_lambert_cannot_hide_it[burley+trowbridge-reitz+v-groove+fresnel-truth1]",
    "test_eon.py::test_a_diffuse_term_in_fit_many_compare_and_mcmc[eon+trowbridge-reitz+v-groove+fresnel-r_d-values0]",
    "test_eon.py::test_a_diffuse_term_in_fit_many_compare_and_mcmc[burley+trowbridge-reitz+v-groove+fresnel-r_d-values1]",
    "test_eon.py::test_a_diffuse_term_in_fit_many_compare_and_mcmc[minnaert+trowbridge-reitz+v-groove+fresnel-k_m-values2]",
    "test_eon.py::test_select_climbs_to_the_rough_diffuse_it_is_asked_to_try",
    # the rendered verdict on a real RGL file: 25-30 s each
    "test_rendered.py::test_the_satin_renders_show_lambert_worse_than_a_lobe_in_both_scenes",
    "test_explorer.py::test_the_explorer_of_an_rgl_file_shows_the_rendered_verdict",
    *(f"test_realdata.py::test_lambert_is_visibly_wrong_and_the_data_s_own_reference_passes_on_every_real_file[{name}]"
      for name in ("cornell_garnet_red.astm", "cornell_krylon_blue.astm", "rgl_golden_paper_pgII.txt")),
}


# Fits of a few seconds each, kept out of the quick loop (`make quick`: under a minute) but in the suite.
SLOW = {
    "test_batch.py::test_a_spectral_fit_continues_on_its_channel_grid_to_the_same_optimum",
    "test_colour_tables.py::test_a_warm_fit_and_its_visual_verdict_import_neither_colour_science_nor_matplotlib",
    "test_readers.py::test_a_foreign_csv_loads_with_columns_and_a_signed_angle_means_the_other_side",
    "test_uncertainty.py::test_correct_model_stated_error_agrees_with_scipys_textbook_error",
    "test_noise_and_adequacy.py::test_a_two_lobe_material_fitted_with_one_lobe_is_not_described",
    "test_uncertainty.py::test_cli_uncertainty_model_json",
    "test_measurements.py::test_shipped_data_regenerate_bit_for_bit",
    "test_family.py::test_gradients_are_finite_where_values_are_for_switched_off_terms",
    "test_models.py::test_jit_and_vmap_agree_with_eager",
    # compile-bound checks of a few seconds; one representative of each stays in the quick loop
    *(f"test_models.py::test_values_and_gradients_finite_at_the_extremes[{case}]" for case in (
        "torrance-sparrow-float32", "torrance-sparrow-float64", "blinn-float32", "phong-float32", "phong-float64",
        "blinn-phong-float32")),
    "test_measurements.py::test_merl_round_trip_is_byte_exact_and_scaled",
    "test_startup.py::test_float64_whichever_is_imported_first",
    "test_programs.py::test_a_program_keeps_a_bounded_number_of_executables_alive",
    "test_models.py::test_float32_on_request_matches_float64",
    "test_family.py::test_every_member_is_its_family_with_its_switches[brdf]",
    "test_batch.py::test_worker_threads_give_the_same_fits_as_one",
    "test_batch.py::test_a_batch_runs_on_one_thread_unless_asked",
    "test_search.py::test_a_search_again_that_ends_in_a_worse_basin_leaves_the_continuation_s_optimum",
    # a fit, or EON's solve compiled, each (3-18 s)
    "test_visual.py::test_fit_judges_visually_and_its_energy_when_first_read_and_once",
    "test_eon.py::test_eon_kd_solved_by_linearised_steps_equals_the_exact_nonlinear_least_squares",
    "test_eon.py::test_burley_equals_mitsuba_principled_without_its_specular",
    "test_eon.py::test_eon_at_zero_roughness_is_lambert_and_is_reciprocal",
    # 8-37 s each on 2 cores (a pipelined batch, a family's switches, a solver program's two paths): make quick had
    # reached 95-130 s
    *(f"test_batch.py::test_the_next_group_s_search_runs_while_the_last_group_is_judged_and_changes_nothing[{s}]"
      for s in ("False", "True")),
    "test_visual.py::test_predict_returns_the_solver_s_values_only_for_the_fitted_samples_at_the_fitted_params",
    "test_family.py::test_every_member_is_its_family_with_its_switches[intensity]",
    "test_programs.py::test_a_single_fit_searches_and_continues_in_one_program",
    "test_coated.py::test_the_coat_is_reciprocal_and_its_gradients_are_finite_at_the_extremes",
    "test_export_renderers.py::test_a_metal_exports_as_metallic_and_says_what_it_drops",
    "test_export_renderers.py::test_materialx_departs_from_the_fit_by_its_energy_compensation_alone",
    "test_rendered.py::test_a_fit_equal_to_the_material_renders_without_difference_and_a_wrong_one_shows",
}
SLOW_PREFIXES = ("test_noise_and_adequacy.py::test_the_right_model_is_judged_adequate_and_recovers_its_parameters",
                 "test_noise_and_adequacy.py::test_the_default_reproduces_a_near_mirror_peak",
                 # fits and visual verdicts of a few seconds each, and Blender's start-up
                 "test_export_renderers.py::test_each_file_reads_back", "test_export_renderers.py::test_an_export_close",
                 "test_export_renderers.py::test_cli_export", "test_export_renderers.py::test_the_blender_script",
                 "test_export_renderers.py::test_a_fit_in_the_renderers_own_model",
                 "test_renderers.py::test_renderer_brdfs_have_finite_gradients")


def pytest_collection_modifyitems(config, items):
    import pytest

    for item in items:
        name = item.nodeid.split("/")[-1]
        if name in HEAVY:
            item.add_marker(pytest.mark.heavy)
            item.add_marker(pytest.mark.slow)
        elif name in SLOW or name.startswith(SLOW_PREFIXES):
            item.add_marker(pytest.mark.slow)
