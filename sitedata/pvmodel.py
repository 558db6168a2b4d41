"""Weather to PV power with pvlib: a PVWatts-type DC and inverter model.

For each instant of an irradiance series (GHI, and DNI and DHI where the file has
them) at the site of :class:`~sitedata.sources.PVSystem`:

1. solar position (pvlib's NREL SPA, numpy form) at the instant;
2. GHI-only data are split into beam and diffuse by the Erbs correlation;
3. plane-of-array irradiance by the Hay-Davies transposition, ground-reflected
   part with the system's albedo;
4. cell temperature by the SAPM thermal model (open rack, glass/polymer) from air
   temperature and wind; without a temperature column the cell is taken at 25 deg C
   (no thermal derate), without a wind column the wind is 1 m/s;
5. PVWatts DC power, P_dc = dc_kW · (POA / 1000) · (1 + gamma_pdc (T_cell - 25)),
   times (1 - losses_percent / 100);
6. PVWatts inverter (efficiency curve with nominal ``eta_inverter``), clipped at
   ``ac_kW``; in pu of the study's base power.

The whole series is modelled once when the data are read; the plant and the
forecasts then see PV power in pu exactly as from a power file.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from .sources import PVSystem

T_CELL_STC = 25.0
WIND_DEFAULT = 1.0  # m/s, where the file has no wind


def solar_zenith(times: pd.DatetimeIndex, system: PVSystem) -> tuple[np.ndarray, np.ndarray]:
    """Apparent zenith and azimuth, degrees, at ``times`` (tz-aware)."""
    import pvlib

    with warnings.catch_warnings():  # pvlib's own use of pandas names pandas deprecates
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", FutureWarning)
        sp = pvlib.solarposition.get_solarposition(times, system.latitude, system.longitude,
                                                   altitude=system.altitude)
    return sp["apparent_zenith"].to_numpy(), sp["azimuth"].to_numpy()


def ac_power(times: pd.DatetimeIndex, ghi: np.ndarray, system: PVSystem, base_kW: float,
             temp_air: np.ndarray | None = None, wind: np.ndarray | None = None,
             dni: np.ndarray | None = None, dhi: np.ndarray | None = None,
             sun: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """PV AC power in pu at ``times`` from irradiance in W/m^2 (steps 1-6 above).
    ``sun``: :func:`solar_zenith` at ``times``, where the caller has it already."""
    import pvlib

    zenith, azimuth = sun if sun is not None else solar_zenith(times, system)
    ghi = np.maximum(np.asarray(ghi, dtype=float), 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", FutureWarning)
        if dni is None:
            parts = pvlib.irradiance.erbs(ghi, zenith, times)
            dni, dhi = np.asarray(parts["dni"], float), np.asarray(parts["dhi"], float)
        dni_extra = np.asarray(pvlib.irradiance.get_extra_radiation(times), dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # at night the sun is below
        poa = pvlib.irradiance.get_total_irradiance(
            system.tilt, system.azimuth, zenith, azimuth, dni, ghi, dhi,
            dni_extra=dni_extra, albedo=system.albedo, model="haydavies")
    g = np.nan_to_num(np.asarray(poa["poa_global"], dtype=float), nan=0.0)
    g = np.maximum(g, 0.0)
    if temp_air is None:
        t_cell = np.full_like(g, T_CELL_STC)
    else:
        par = pvlib.temperature.TEMPERATURE_MODEL_PARAMETERS["sapm"]["open_rack_glass_polymer"]
        w = np.full_like(g, WIND_DEFAULT) if wind is None else np.asarray(wind, float)
        t_cell = np.asarray(pvlib.temperature.sapm_cell(g, np.asarray(temp_air, float), w,
                                                        **par), dtype=float)
    pdc = pvlib.pvsystem.pvwatts_dc(g, t_cell, system.dc_kW, system.gamma_pdc,
                                    temp_ref=T_CELL_STC)
    pdc = np.asarray(pdc, dtype=float) * (1.0 - system.losses_percent / 100.0)
    pac = pvlib.inverter.pvwatts(pdc, system.ac_kW / system.eta_inverter,
                                 eta_inv_nom=system.eta_inverter)
    pac = np.clip(np.nan_to_num(np.asarray(pac, dtype=float)), 0.0, system.ac_kW)
    return pac / base_kW


def sun_up(times: pd.DatetimeIndex, system: PVSystem,
           sun: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """cos of the apparent zenith where the sun is up, else 0: the night mask of a
    PV series without clear-sky irradiance (the forecasts set PV to zero where it is
    0). ``sun``: :func:`solar_zenith` at ``times``, where the caller has it already."""
    zenith, _ = sun if sun is not None else solar_zenith(times, system)
    return np.maximum(np.cos(np.radians(zenith)), 0.0)


def sun_mismatch(times: pd.DatetimeIndex, values: np.ndarray, system: PVSystem,
                 sun: tuple[np.ndarray, np.ndarray] | None = None) -> str | None:
    """Why a PV series (irradiance or power) cannot belong to the site of ``system``
    at ``times``, or None: more than NIGHT_SHARE of its energy falls while the sun
    is below the horizon there. The message names the shift of its daily profile
    against the sun's and what it most likely is: timestamps in another zone than
    they say, or a longitude of the wrong sign. ``sun``: :func:`solar_zenith` at
    ``times``, where the caller has it already."""
    zenith, _ = sun if sun is not None else solar_zenith(times, system)
    y = np.nan_to_num(np.maximum(np.asarray(values, dtype=float), 0.0))
    total = y.sum()
    if not total > 0:
        return None
    night = float(y[zenith > 92.0].sum() / total)  # below -2 deg: no twilight doubt
    if night <= NIGHT_SHARE:
        return None
    # the shift of the series' daily profile against the sun's: the difference of
    # their centres on the 24-h circle (weighted by energy and by cos zenith)
    utc = times.tz_convert("UTC")
    angle = 2.0 * np.pi * (utc.hour + utc.minute / 60.0).to_numpy() / 24.0
    up = np.maximum(np.cos(np.radians(zenith)), 0.0)
    centre = np.angle(np.sum(y * np.exp(1j * angle)))
    sun_centre = np.angle(np.sum(up * np.exp(1j * angle)))
    shift = float(np.angle(np.exp(1j * (centre - sun_centre)))) * 24.0 / (2.0 * np.pi)
    lon_shift = 2.0 * system.longitude / 15.0  # the shift a longitude of the wrong sign gives
    lon_shift = (lon_shift + 12.0) % 24.0 - 12.0
    if abs(shift - lon_shift) <= 1.0 and abs(lon_shift) >= 2.0:
        likely = (f"the longitude {system.longitude:g} has the wrong sign? "
                  f"({-system.longitude:g} puts the sun where the series has it)")
    else:
        likely = ("its timestamps are in another zone than they say? (local times stamped "
                  "UTC, or the wrong time_zone)")
    return (f"{night:.0%} of its energy falls while the sun is below the horizon at "
            f"latitude {system.latitude:g}, longitude {system.longitude:g}; its daily "
            f"profile is {abs(shift):.1f} h {'later' if shift > 0 else 'earlier'} than the "
            "sun's "
            f"there: {likely}")


# the share of a PV series' energy that may fall while the sun is down (a stamp at
# an interval's start or end, a sensor's offset): far below what a wrong zone or a
# wrong longitude gives (a third or more)
NIGHT_SHARE = 0.05
